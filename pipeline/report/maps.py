"""Maps over the image: projection uncertainty (contours) and projection difference (heat map).

Both take a grid (u (n_u,), v (n_v,), values (n_v, n_u) with NaN outside the image circle), so
they draw whatever pipeline.quality computed; observed points show where the calibration had
data and where the map extrapolates.
"""

import io
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

# matplotlib's object API without pyplot: a command that draws one map starts faster.


def _subplots(width_px, height_px):
    fig = Figure(figsize=(7.5, 7.5 * height_px / width_px + 0.8))
    FigureCanvasAgg(fig)
    return fig, fig.add_subplot()


def _frame(ax, width_px, height_px, title):
    ax.add_patch(Rectangle((-0.5, -0.5), width_px, height_px, fill=False, lw=0.8))
    ax.set_xlim(-0.02 * width_px, 1.02 * width_px)
    ax.set_ylim(1.02 * height_px, -0.02 * height_px)  # v down, as in the image
    ax.set_aspect("equal")
    ax.set_xlabel("u [px]")
    ax.set_ylabel("v [px]")
    ax.set_title(title, fontsize=10)


def _levels(values):
    finite = values[np.isfinite(values)]
    top = float(np.percentile(finite, 99)) if len(finite) else 1.0
    low = float(finite.min()) if len(finite) else 0.0
    return np.linspace(low, max(top, low * 1.0001 + 1e-12), 12)


def uncertainty_figure(u, v, std_px, width_px, height_px, observed_uv=None, title=""):
    """Filled contours of std_px (n_v, n_u), values above the 99th percentile in the top band."""
    fig, ax = _subplots(width_px, height_px)
    levels = _levels(std_px)
    filled = ax.contourf(u, v, np.clip(std_px, None, levels[-1]), levels=levels,
                         cmap="viridis", extend="max")
    lines = ax.contour(u, v, std_px, levels=levels[::2], colors="w", linewidths=0.5)
    ax.clabel(lines, fontsize=6, fmt="%.3g")
    if observed_uv is not None and len(observed_uv):
        ax.plot(observed_uv[:, 0], observed_uv[:, 1], ".", ms=1.5, color="tab:red",
                alpha=0.6, label=f"observed points ({len(observed_uv)})")
        ax.legend(fontsize=7, loc="lower right")
    fig.colorbar(filled, ax=ax, shrink=0.8, label="projection std [px]")
    _frame(ax, width_px, height_px, title)
    fig.tight_layout()
    return fig


def diff_figure(u, v, diff_px, width_px, height_px, title=""):
    """Heat map of diff_px (n_v, n_u) in px."""
    fig, ax = _subplots(width_px, height_px)
    du, dv = (u[1] - u[0]) / 2 if len(u) > 1 else 0.5, (v[1] - v[0]) / 2 if len(v) > 1 else 0.5
    finite = diff_px[np.isfinite(diff_px)]
    image = ax.imshow(diff_px, extent=(u[0] - du, u[-1] + du, v[-1] + dv, v[0] - dv),
                      cmap="magma", vmin=0.0,
                      vmax=float(finite.max()) if len(finite) and finite.max() > 0 else 1.0,
                      interpolation="nearest")
    fig.colorbar(image, ax=ax, shrink=0.8, label="projection difference [px]")
    _frame(ax, width_px, height_px, title)
    fig.tight_layout()
    return fig


def to_png(fig, dpi=110):
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()


def save_png(fig, path, dpi=110):
    """Write the figure as PNG through a temporary file (no half image on failure)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(to_png(fig, dpi))
    tmp.replace(path)
    return path
