"""Quality of a calibration pixel by pixel: projection uncertainty maps and the projection
difference of two calibrations (docs/uncertainty.md). Reads results dicts through
pipeline.results (Results) and draws nothing: after adjust; report, use and workflow
show its maps."""
