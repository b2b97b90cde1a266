# The committed sample block (sample_images/): the paper's calibration room and lens at
# 3000 x 2000 px with 12 um pixels (the same 36 x 24 mm sensor as the 4500 x 3000, 8 um
# Kodak DCS 14n, so the same lens geometry), 30 mm discs so the periphery stays >= 5 px,
# 8-bit sRGB JPEG (quality 95, no chroma subsampling) to keep the folder small.
#   fisheye synth configs/synth_default.yaml --out sample_images
# Every key is optional; the values below are the defaults unless marked "sample".
seed: 1
jobs: 0                       # render processes, 0: one per core
room:
  x_min_m: -2.0
  x_max_m: 2.0
  y_min_m: -2.5
  y_max_m: 2.5
  height_m: 3.0
  reflectance: 0.5
camera:                       # the truth camera (docs/conventions.md)
  model: equisolid            # switch: equidistant | equisolid | orthographic | perspective | stereographic
  width_px: 3000              # sample (full size: 4500)
  height_px: 2000             # sample (full size: 3000)
  pixel_size_mm: 0.012        # sample (full size: 0.008)
  c: null                     # null: 7.9983 mm for equisolid, matched for the other models
  x0: -0.1411
  y0: -0.0214
  A1: 1.46e-05
  A2: 1.845e-06
  A3: -5.075e-09
  B1: 2.4e-06
  B2: -1.6e-06
  C1: 2.0e-05
  C2: -1.0e-05
  field_of_view_deg: 180.0    # switch: 190 (with model: equidistant) for the 190-degree lens
  drift: false                # switch: image-variant c, x0, y0 (paper Table 5)
  drift_c_mm: 0.020
  drift_x0_mm: 0.020
  drift_y0_mm: 0.065
targets:
  dictionary: DICT_4X4_250
  dot_diameter_m: 0.03        # sample (default 0.020)
  marker_side: 5.0
  marker_offset: 4.5
  polarity: bright
layout:
  n_targets: 141
  ring_step_deg: 5.0
  max_incidence_deg: 85.0
  coded_max_incidence_deg: 60.0
  first_uncoded_id: 1000
  check_every: 10
  gap: 1.0
stations:
  height_m: 1.35
  convergent: true
  offset: 0.5
  tilt_deg: 40.0
  height_step_m: 0.25
render:
  supersample: 6
  blur_sigma_px: 0.6
  vignetting: 0.4
  chromatic_aberration: 2.0e-4
  noise: true
  full_well_e: 20000.0
  read_noise_e: 8.0
  exposure: 0.85
  bit_depth: 8
  format: jpg                 # sample (default png)
  jpeg_quality: 95
  png_compression: 3
output:
  dir: ../sample_images
