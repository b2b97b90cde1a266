"""Orientation from known points, used by both identification (match) and the adjustment:
robust closed-form spatial resection on unit rays, its least-squares refinement, forward
intersection, and the linearised projection they share. Depends only on pipeline.camera."""
