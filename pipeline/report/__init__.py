"""Reports: statistics computed first (residuals, tables), rendered second (figures, HTML)."""
