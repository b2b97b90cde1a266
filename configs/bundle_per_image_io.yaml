# Bundle adjustment with image-variant c, x0, y0 and one common set of A, B, C (Maas 1998;
# the parameterisation the paper's software could not run). Swap interior to per_image for
# the paper's Table 5 (every parameter per image).
camera:
  width_px: 3000
  height_px: 2000
  pixel_size_mm: 0.012
  model: equisolid
  c_mm: 8.0
targets:
  dot_diameter_m: 0.03
input:
  images: ../sample_images/images
  reference: ../sample_images/reference.csv
adjustment:
  mode: bundle
  interior: per_image_io
  datum: free
output:
  dir: ../runs/bundle_per_image_io
