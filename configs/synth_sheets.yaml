# Eight A4 board sheets (`fisheye targets --board 8`: 44 targets each, d = 8 mm) at random
# poses on the walls and the floor of a 2.4 x 2.8 x 2.4 m room, seen by a 24 MP full-frame
# camera (6000 x 4000 px, 6 um) with the paper's 8 mm lens, no reference in the run config:
#   fisheye synth configs/synth_sheets.yaml --out build/synth_sheets
# (the truth keeps the targets' room coordinates in truth/reference.csv). Used by
# `python -m bench boards`. Every other key takes its default (configs/synth_default.yaml).
seed: 3
room: {x_min_m: -1.2, x_max_m: 1.2, y_min_m: -1.4, y_max_m: 1.4, height_m: 2.4}
camera: {width_px: 6000, height_px: 4000, pixel_size_mm: 0.006}
stations: {height_m: 1.2}
survey: {reference: false, sheets: 8, sheet_page: A4}
render: {supersample: 4}
output:
  dir: ../build/synth_sheets
