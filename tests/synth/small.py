"""Small synth configs for fast tests: the paper's 36 x 24 mm sensor at low resolution."""

TINY = {"camera": {"width_px": 450, "height_px": 300, "pixel_size_mm": 0.08}}
SMALL = {"camera": {"width_px": 900, "height_px": 600, "pixel_size_mm": 0.04}}
