"""Photogrammetric self-calibration of fisheye lenses after Schneider, Schwalbe & Maas (2009)."""

__version__ = "0.1.0"
