# The full-size synthetic block: the paper's camera (Kodak DCS 14n, 4500 x 3000 px, 8 um)
# with its equisolid 8 mm lens (docs/conventions.md) in the paper's calibration room, the
# default targets (20 mm discs), 8-bit sRGB PNG. `make synth` renders it:
#   fisheye synth configs/synth_full.yaml --out build/synth_full
# Every other key takes its default; configs/synth_default.yaml lists them all.
seed: 1
camera:
  width_px: 4500
  height_px: 3000
  pixel_size_mm: 0.008
render:
  format: png
  bit_depth: 8
output:
  dir: ../build/synth_full
