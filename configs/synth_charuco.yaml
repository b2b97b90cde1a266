# A ChArUco board moved in front of the paper's 180-degree equisolid lens, 20 views
# (docs/charuco.md): fisheye synth configs/synth_charuco.yaml --out build/synth_charuco
# The sensor is the 36 x 24 mm one at 2250 x 1500 px (16 um pixels): the same lens geometry.
seed: 1
camera:
  model: equisolid
  width_px: 2250
  height_px: 1500
  pixel_size_mm: 0.016
  field_of_view_deg: 180.0
charuco:
  board: {squares_x: 12, squares_y: 9, square_m: 0.06, marker_m: 0.045,
          dictionary: DICT_4X4_250}
  views: 20
  distance_m: 0.5
  max_incidence_deg: 65.0
  max_tilt_deg: 50.0
render:
  supersample: 6
  blur_sigma_px: 0.6
  noise: true
  bit_depth: 8
  format: png
output:
  dir: ../build/synth_charuco
