"""Using a calibration: rectified views, exports to other software, printable targets.

camera_file  load_cameras / load_camera (results.json, truth/camera.json, our camera file)
views        PerspectiveView, PanoramaView, view_rotation
rectify      remap_tables, apply_tables, rectify_files
export       fit_opencv, export_fit, holds_up_to_deg (OpenCV fisheye and rational models)
targets      TargetDesign, layout;  sheets: write_sheets (PDF, PNG, targets.csv)
*_command    the `fisheye rectify | export | targets` subcommands; options: their CLI options
See docs/using.md.
"""
