"""Report figures (matplotlib, headless): one function per figure, each returning a Figure.

Figure numbers refer to the paper: distortion curves (Fig. 6), residual vectors (Fig. 7),
stations and points (Fig. 8).
"""

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pipeline.camera import rotation_matrix  # noqa: E402

MODEL_COLOURS = {"equidistant": "tab:blue", "equisolid": "tab:green", "orthographic": "tab:red",
                 "stereographic": "tab:purple", "perspective": "tab:gray"}


def _finish(ax, xlabel, ylabel, legend=True):
    """Labels, grid and legend of a line plot."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    if legend:
        ax.legend(fontsize=8)


def radial_distortion_mm(params, radius_mm):
    """A1 r^3 + A2 r^5 + A3 r^7: the radial part of the additional parameters."""
    r = np.asarray(radius_mm, dtype=float)
    return params[3] * r**3 + params[4] * r**5 + params[5] * r**7


def distortion_curves(curves, pixel_size_mm, r_max_mm):
    """Fig. 6: radial distortion of each model over the observed image radius.

    curves: iterable of (label, model, params (10,)). A curve far larger than the others
    (orthographic and perspective need hundreds of pixels) is clipped and says so in its label,
    so the fisheye models stay readable.
    """
    r = np.linspace(0, r_max_mm, 200)
    values = [(label, model, radial_distortion_mm(params, r) / pixel_size_mm)
              for label, model, params in curves]
    peaks = sorted(float(np.abs(v).max()) for _, _, v in values)
    limit = None
    if len(peaks) > 1 and peaks[-1] > 5 * peaks[0] and peaks[0] > 0:
        small = [p for p in peaks if p < 10 * peaks[0]]
        limit = 1.3 * max(small)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for label, model, v in values:
        peak = float(np.abs(v).max())
        if limit is not None and peak > limit:
            label = f"{label} (off scale: {peak:.3g} px at the edge)"
        ax.plot(r, v, label=label, color=MODEL_COLOURS.get(model))
    if limit is not None:
        ax.set_ylim(-limit, limit)
    ax.axhline(0, color="k", lw=0.5)
    ax.set_title("Radial distortion A1 r^3 + A2 r^5 + A3 r^7 per model")
    _finish(ax, "image radius r [mm]", "radial distortion dr [px]")
    fig.tight_layout()
    return fig


def residual_vectors(residuals, image, width_px, height_px, magnification=None):
    """Fig. 7: magnified residual vectors of one image on its sensor outline."""
    sel = residuals.images == image
    uv, v = residuals.uv_px[sel], residuals.residual_px[sel]
    longest = float(np.max(np.hypot(*v.T))) if len(v) else 0.0
    if magnification is None:
        magnification = 0.05 * max(width_px, height_px) / longest if longest > 0 else 1.0
    fig, ax = plt.subplots(figsize=(6, 6 * height_px / width_px + 0.6))
    ax.add_patch(plt.Rectangle((0, 0), width_px, height_px, fill=False, lw=0.8))
    ax.plot(uv[:, 0], uv[:, 1], ".", ms=2, color="k")
    ax.quiver(uv[:, 0], uv[:, 1], v[:, 0] * magnification, v[:, 1] * magnification,
              angles="xy", scale_units="xy", scale=1, color="tab:red", width=0.003)
    rms = np.sqrt(np.mean(np.sum(v**2, axis=1))) if len(v) else 0.0
    ax.set_title(f"{image}: {len(v)} points, RMS {rms:.3f} px, vectors x{magnification:.0f}")
    ax.set_xlim(-0.02 * width_px, 1.02 * width_px)
    ax.set_ylim(1.02 * height_px, -0.02 * height_px)
    ax.set_aspect("equal")
    ax.set_xlabel("u [px]")
    ax.set_ylabel("v [px]")
    fig.tight_layout()
    return fig


def stations_and_points(results):
    """Fig. 8: object points by role and camera stations with their viewing directions."""
    ids, xyz, _, roles = results.point_arrays()
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    roles = np.array(roles)
    for role, colour in (("control", "tab:blue"), ("check", "tab:orange"), ("tie", "tab:gray")):
        sel = roles == role
        if sel.any():
            ax.scatter(*xyz[sel].T, s=6, color=colour, label=f"{role} ({sel.sum()})")
    span = np.ptp(xyz, axis=0).max() if len(xyz) else 1.0
    for name in results.images:
        ext = results.exterior(name)
        axis = rotation_matrix(ext[3:]) @ np.array([0.0, 0.0, -1.0]) * 0.15 * span
        ax.quiver(*ext[:3], *axis, color="tab:red", lw=1.2)
        ax.text(*ext[:3], f" {name}", fontsize=6)
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_zlabel("Z [m]")
    ax.set_title("Camera stations (red: viewing direction) and object points")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig


def recovered_field(results):
    """Plan (X, Y) and elevation (X, Z) of the points a run without a survey determined, and
    its stations; matched uncoded targets (ids u<N>) apart from the coded ones."""
    ids, xyz, _, _ = results.point_arrays()
    uncoded = np.array([str(p).startswith("u") for p in ids], bool)
    centres = np.array([results.exterior(n)[:3] for n in results.images]).reshape(-1, 3)
    unit = "m" if results.survey.get("scale") in ("distances", "boards") else "arbitrary unit"
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    for ax, (i, j, name) in zip(axes, ((0, 1, "plan"), (0, 2, "elevation"))):
        for sel, colour, label in ((~uncoded, "tab:blue", "coded"),
                                   (uncoded, "tab:orange", "uncoded (matched)")):
            if sel.any():
                ax.plot(xyz[sel, i], xyz[sel, j], ".", ms=4, color=colour,
                        label=f"{label} ({int(sel.sum())})")
        ax.plot(centres[:, i], centres[:, j], "^", ms=6, color="tab:red", label="stations")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(name)
        _finish(ax, f"{'XYZ'[i]} [{unit}]", f"{'XYZ'[j]} [{unit}]", legend=name == "plan")
    fig.tight_layout()
    return fig


def residuals_against_angles(residuals):
    """Residual length against incidence angle, and radial / tangential parts against azimuth."""
    v = residuals.residual_px
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    a1.plot(residuals.incidence_deg, np.hypot(*v.T), ".", ms=3, alpha=0.6)
    _finish(a1, "incidence angle [deg]", "|residual| [px]", legend=False)
    az = np.radians(residuals.azimuth_deg)
    # Image v points down: the outward radial direction in pixels is (cos az, -sin az).
    radial = v[:, 0] * np.cos(az) - v[:, 1] * np.sin(az)
    tangential = -v[:, 0] * np.sin(az) - v[:, 1] * np.cos(az)
    a2.plot(residuals.azimuth_deg, radial, ".", ms=3, alpha=0.6, label="radial")
    a2.plot(residuals.azimuth_deg, tangential, ".", ms=3, alpha=0.6, label="tangential")
    _finish(a2, "azimuth about the image centre [deg]", "residual [px]")
    fig.tight_layout()
    return fig


def to_png(fig, dpi=110):
    """PNG bytes of a figure; the figure is closed."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    plt.close(fig)
    return buffer.getvalue()
