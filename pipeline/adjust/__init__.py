"""Adjustment engine: spatial resection and self-calibrating bundle adjustment
(docs/adjustment.md); `adjust` returns an AdjustmentResult whose results() is the Results."""

from pipeline.adjust.engine import adjust

__all__ = ["adjust"]
