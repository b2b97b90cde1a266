"""Using a calibration: rectified views, exports to other software, printable targets."""
