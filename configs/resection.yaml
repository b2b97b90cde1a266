# Spatial resection of the central upward image (paper Table 2): exterior orientation and the
# interior orientation with A1-A3 from the fixed reference coordinates of the targets.
camera:
  width_px: 3000
  height_px: 2000
  pixel_size_mm: 0.012
  model: equisolid
  c_mm: 8.0
targets:
  dot_diameter_m: 0.03
input:
  images: ../sample_images/images/img_00.jpg
  reference: ../sample_images/reference.csv
adjustment:
  mode: resection
  parameters: [c, x0, y0, A1, A2, A3]
  datum: control
output:
  dir: ../runs/resection
