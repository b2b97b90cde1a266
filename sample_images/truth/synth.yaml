# The effective synth config of this block: `fisheye synth` it to re-render.
seed: 1
jobs: 0
room:
  x_min_m: -2.0
  x_max_m: 2.0
  y_min_m: -2.5
  y_max_m: 2.5
  height_m: 3.0
  reflectance: 0.5
camera:
  model: equisolid
  width_px: 3000
  height_px: 2000
  pixel_size_mm: 0.012
  c: null
  x0: -0.1411
  y0: -0.0214
  A1: 1.46e-05
  A2: 1.845e-06
  A3: -5.075e-09
  B1: 2.4e-06
  B2: -1.6e-06
  C1: 2.0e-05
  C2: -1.0e-05
  field_of_view_deg: 180.0
  drift: false
  drift_c_mm: 0.02
  drift_x0_mm: 0.02
  drift_y0_mm: 0.065
targets:
  dictionary: DICT_4X4_250
  dot_diameter_m: 0.03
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
  chromatic_aberration: 0.0002
  noise: true
  full_well_e: 20000.0
  read_noise_e: 8.0
  exposure: 0.85
  bit_depth: 8
  format: jpg
  jpeg_quality: 95
  png_compression: 3
