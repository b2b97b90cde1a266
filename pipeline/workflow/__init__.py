"""What users run: `fisheye run` (detect -> match -> adjust -> report) and `fisheye compare`."""
