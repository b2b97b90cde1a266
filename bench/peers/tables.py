"""Markdown tables and the small statistics that summarise several seeds in one cell."""

import math

import numpy as np


def markdown(headers, rows):
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def num(value, digits=3):
    """A number with `digits` significant digits; '-' for NaN / None."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    value = float(value)
    if value == 0:
        return "0"
    if abs(value) >= 10 ** digits or abs(value) < 1e-3:
        return f"{value:.{digits - 1}e}"
    return f"{value:.{digits}g}"


def quadratic_mean(values):
    """RMS over seeds of per-seed RMS values (NaN when none)."""
    v = np.asarray([x for x in values if np.isfinite(x)], float)
    return float(np.sqrt(np.mean(v**2))) if v.size else float("nan")


def median(values):
    v = np.asarray([x for x in values if np.isfinite(x)], float)
    return float(np.median(v)) if v.size else float("nan")


def maximum(values):
    v = np.asarray([x for x in values if np.isfinite(x)], float)
    return float(v.max()) if v.size else float("nan")


def loglog_slope(x, y):
    """Exponent k of y ~ x^k by least squares on logs (np.polyfit); NaN with < 2 points."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])
