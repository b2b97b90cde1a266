# Written by `fisheye synth`: run `fisheye run config.yaml` in this folder.
camera:
  width_px: 3000
  height_px: 2000
  pixel_size_mm: 0.012
  model: equisolid
  c_mm: 8.0
targets:
  dictionary: DICT_4X4_250
  dot_diameter_m: 0.03
  marker_side: 5.0
  marker_offset: 4.5
  polarity: bright
input:
  images: images
  reference: reference.csv
adjustment:
  mode: bundle
  interior: common
output:
  dir: out
