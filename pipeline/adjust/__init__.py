"""Adjustment engine: spatial resection and self-calibrating bundle adjustment (SPEC 4, 5)."""

from pipeline.adjust.engine import adjust
from pipeline.adjust.results import AdjustmentResult
from pipeline.orient.resection import ResectionEstimate, refine_exterior, robust_resection

__all__ = ["AdjustmentResult", "ResectionEstimate", "adjust", "refine_exterior",
           "robust_resection"]
