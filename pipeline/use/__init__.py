"""Using a calibration: rectified views, exports to other software, printable targets.

camera_file  load_cameras / load_camera (results.json, truth/camera.json, our camera file)
views        PerspectiveView, PanoramaView, view_rotation
rectify      remap_tables, apply_tables, rectify_files, sidecar_writer
export       fit_opencv, export_fit, holds_up_to_deg (OpenCV fisheye and rational models)
export_files write_opencv_yaml, write_colmap, colmap_fit, fitted_field_deg
targets      TargetDesign, layout;  sheets: write_sheets (PDF, PNG, targets.csv)
The `fisheye rectify | export | targets` subcommands are in pipeline.commands.
See docs/using.md.
"""
