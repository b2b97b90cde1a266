"""Quality of a calibration pixel by pixel: projection uncertainty maps and the projection
difference of two calibrations (docs/uncertainty.md). After adjust, before report."""
