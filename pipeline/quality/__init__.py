"""Quality of a calibration pixel by pixel: projection uncertainty maps and the projection
difference of two calibrations (docs/uncertainty.md). Reads results dicts through
pipeline.report.results_view, so it comes after report; use and workflow come after it."""
