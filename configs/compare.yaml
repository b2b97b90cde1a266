# `fisheye compare configs/compare.yaml`: every model x parameter set for spatial resection
# (paper Table 1), the bundle (Tables 3, 4) and the bundle with image-variant interior
# orientation (Tables 5, 6), on the sample block.
camera:
  width_px: 3000
  height_px: 2000
  pixel_size_mm: 0.012
  model: equisolid          # the model whose bundle finds gross errors before comparing
  c_mm: 8.0
targets:
  dot_diameter_m: 0.03
input:
  images: ../sample_images/images
  reference: ../sample_images/reference.csv
compare:
  models: [equidistant, equisolid, orthographic, stereographic, perspective]
  adjustments: [resection, bundle, bundle_per_image]
  resection_image: img_00
output:
  dir: ../runs/compare
