# The default synthetic block (sample_images/, made by `fisheye synth configs/synth_default.yaml`):
# the paper's calibration room seen by its equisolid Nikkor 8 mm at 3000 x 2000 px, 12 um
# pixels. `make demo` runs `fisheye run` on it: detection, matching, the self-calibrating
# bundle with all ten parameters, the model comparison and report.html.
camera:
  width_px: 3000
  height_px: 2000
  pixel_size_mm: 0.012
  model: equisolid
  c_mm: 8.0                 # nominal start value; the adjustment estimates c
targets:
  dot_diameter_m: 0.03      # the sample block's discs (default 0.020)
input:
  images: ../sample_images/images
  reference: ../sample_images/reference.csv
  truth: ../sample_images/truth/camera.json   # the report compares the estimates with it
adjustment:
  mode: bundle
  interior: common
  datum: free
report:
  compare: true             # the paper's Tables 1, 3-6 in the report
output:
  dir: ../runs/sample_block
