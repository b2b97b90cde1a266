"""report.html: one self-contained file, figures embedded as base64 PNG / JPEG."""

import base64
import html
from pathlib import Path

import cv2
import numpy as np

from pipeline.camera import EXTERIOR_NAMES, pixel_to_image_mm
from pipeline.detect.imageio import READ_AS_STORED
from pipeline.io import atomic_write
from pipeline.report import figures, maps, tables
from pipeline.report.residuals import compute_residuals

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; }
table { border-collapse: collapse; margin: .6em 0 1.2em; font-size: .9em; }
th, td { border: 1px solid #ccc; padding: .25em .6em; text-align: right; }
th { background: #f0f0f0; } td:first-child, th:first-child { text-align: left; }
figure { margin: 1em 0; } figcaption { font-size: .85em; color: #555; }
img { max-width: 100%; } .summary td { text-align: left; } .warn { color: #a40; }
.thumbs img { width: 32%; margin: .3%; }
"""


def _img(data, mime, alt):
    encoded = base64.b64encode(data).decode("ascii")
    return f'<img src="data:{mime};base64,{encoded}" alt="{html.escape(alt)}">'


def _figure(fig, caption):
    return (f"<figure>{_img(figures.to_png(fig), 'image/png', caption)}"
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _thumbnail(path, max_side=900):
    image = cv2.imread(str(path), cv2.IMREAD_COLOR | READ_AS_STORED)
    if image is None:
        return None
    scale = max_side / max(image.shape[:2])
    if scale < 1:
        image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 80])
    return data.tobytes() if ok else None


def _eccentricity(entry):
    if not entry:
        return "not applied (targets.eccentricity: off, or not a bundle)"
    measured = entry.get("measured_diameter_m")
    size = f", the disc images say {measured * 1000:.3g} mm" if measured else ""
    return (f"{entry['n']} observations corrected, RMS {entry['rms_px']:.4f} px, max "
            f"{entry['max_px']:.4f} px (d = {entry['diameter_m'] * 1000:g} mm{size}; "
            f"{entry['normals']['none']} targets off any local plane left as measured)")


def _summary(results):
    rows = [
        ("model", results.model), ("mode", results.mode),
        ("interior orientation", results.interior_mode),
        ("datum", results.datum),
        ("converged", f"{results.converged} after {results.iterations} iterations"),
        ("sigma0", f"{results.sigma0_px:.4f} px"),
        ("observations / unknowns / redundancy",
         f"{results.n_observations} / {results.n_unknowns} / {results.redundancy}"),
        ("object point precision RMS X, Y, Z",
         ", ".join(f"{results.object_precision_rms_mm[k]:.3f}" for k in "XYZ") + " mm"),
        ("outliers removed", str(len(results.outliers))),
        ("eccentricity correction", _eccentricity(results.eccentricity)),
    ]
    survey = results.survey  # a run without a survey (pipeline.adjust.unsurveyed)
    if survey:
        factor = survey.get("scale_factor")
        if survey.get("scale") == "boards":
            rows.append(("scale", f"from the layouts of {len(survey['boards']['boards'])} "
                         f"board(s); frame of board {survey['boards']['datum']}"))
        else:
            rows.append(("scale", "arbitrary (no reference, no distances)" if factor is None
                         else f"from {len(survey['distances'])} distance(s): factor "
                         f"{factor['value']:.6g} +/- {factor['std']:.2g}"))
    check = results.check_points
    if check and check.get("n"):
        rows.append(("check points RMS dX, dY, dZ",
                     f"{check['n']} points: "
                     + ", ".join(f"{check['rms_mm'][k]:.3f}" for k in "XYZ") + " mm"))
    return tables.html_table(["quantity", "value"], rows, "summary")


def distortion_curves_for(results, comparison_results):
    """Curves of the +A bundle result of every compared model, else of this result."""
    sources = comparison_results or {results.model: results}
    return [(model, model, res.camera_params()) for model, res in sources.items()]


def observed_radius_mm(results, residuals):
    """Largest distance of an observed image point from the principal point."""
    info = results.camera
    if not len(residuals.uv_px):
        return 0.5 * info.pixel_size_mm * np.hypot(info.width_px, info.height_px)
    xy = pixel_to_image_mm(residuals.uv_px, info.width_px, info.height_px, info.pixel_size_mm)
    return float(np.hypot(*(xy - results.camera_params()[1:3]).T).max())


def _quality_maps(info, residuals, uncertainty, diff_maps):
    """Figures of pipeline.quality's maps (docs/uncertainty.md), computed by the caller."""
    parts = []
    if uncertainty is not None:
        grid = uncertainty.grid
        parts.append(_figure(maps.uncertainty_figure(
            grid.u, grid.v, grid.image(uncertainty.std_px), info.width_px, info.height_px,
            residuals.uv_px, f"median {np.median(uncertainty.std_px):.3g} px, max "
            f"{uncertainty.std_px.max():.3g} px up to {uncertainty.field_deg:.0f} deg"),
            "Projection uncertainty: std of the projection of the ray behind each pixel, "
            "at infinity (fisheye uncertainty); red: observed points"))
    for label, dmap in diff_maps:
        grid = dmap.grid
        parts.append(_figure(maps.diff_figure(
            grid.u, grid.v, grid.image(dmap.diff_px), info.width_px, info.height_px,
            f"{label}: RMS {dmap.rms_px:.3g} px, max {dmap.max_px:.3g} px"),
            f"Projection difference {label} (fisheye diff, bundle +A)"))
    return parts


def build_report(results, observations, comparison_rows=None, comparison_results=None,
                 overlays=(), truth=None, title="Fisheye calibration report",
                 uncertainty=None, diff_maps=()):
    """The report as an HTML string.

    results: pipeline.results.Results; comparison_rows: comparison.csv rows (fisheye compare);
    comparison_results: {model: Results} used for the distortion curves; overlays: detection
    overlay image paths; truth: a synthetic block's truth/camera.json dict, compared with the
    estimates; uncertainty: the run's UncertaintyMap; diff_maps: [(label, DiffMap)] of the
    comparison (docs/uncertainty.md).
    """
    info = results.camera
    residuals = compute_residuals(results, observations)
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             f"<title>{html.escape(title)}</title><style>{STYLE}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>", "<h2>Summary</h2>", _summary(results)]
    if not results.converged:
        parts.append("<p class='warn'>The adjustment did not converge; figures show its last "
                     "iterate.</p>")
    if comparison_rows:
        parts.append("<h2>Model comparison</h2>")
        for adjustment, (header, body) in tables.comparison_grids(comparison_rows).items():
            parts.append(f"<h3>{html.escape(tables.ADJUSTMENT_TITLES[adjustment])}</h3>")
            parts.append(tables.html_table(header, body))
    parts.append("<h2>Interior orientation (paper Table 2)</h2>")
    parts.append(tables.html_table(["parameter", "value", "std", "unit"],
                                   tables.parameter_body(results)))
    for image in results.interior_per_image:
        parts.append(f"<h3>Image {html.escape(image)}</h3>")
        parts.append(tables.html_table(["parameter", "value", "std", "unit"],
                                       tables.parameter_body(results, image)))
    if truth is not None:
        parts.append("<h2>Estimates against the synthetic truth</h2>")
        if truth.get("model") != results.model:
            parts.append(f"<p class='warn'>The truth model is {html.escape(truth['model'])}; "
                         f"this adjustment used {html.escape(results.model)}.</p>")
        parts.append(tables.html_table(["parameter", "truth", "estimate", "std",
                                        "(estimate - truth) / std"],
                                       tables.truth_body(results, truth)))
    parts.append("<h2>Correlations |r| &ge; 0.7</h2>")
    corr = tables.correlation_body(results)
    parts.append(tables.html_table(["a", "b", "r"], corr) if corr else "<p>none</p>")
    parts.append("<h2>Exterior orientation (m, gon)</h2>")
    parts.append(tables.html_table(["image", *EXTERIOR_NAMES],
                                   tables.exterior_body(results)))
    parts.append("<h2>Figures</h2>")
    parts.append(_figure(figures.distortion_curves(distortion_curves_for(results,
                                                                         comparison_results),
                                                   info.pixel_size_mm,
                                                   observed_radius_mm(results, residuals)),
                         "Radial distortion curves over the image radius (paper Fig. 6)"))
    parts.append(_figure(figures.stations_and_points(results),
                         "Camera stations and object points (paper Fig. 8)"))
    if results.survey:
        parts.append(_figure(figures.recovered_field(results),
                             "The recovered target field, plan and elevation (no survey)"))
    parts.append(_figure(figures.residuals_against_angles(residuals),
                         f"Residuals against incidence angle and azimuth "
                         f"(RMS {residuals.rms_px():.3f} px)"))
    parts += _quality_maps(info, residuals, uncertainty, diff_maps)
    for image in results.images:
        parts.append(_figure(figures.residual_vectors(residuals, image, info.width_px,
                                                      info.height_px),
                             f"Magnified residual vectors, image {image} (paper Fig. 7)"))
    thumbs = [(Path(p), _thumbnail(p)) for p in overlays]
    thumbs = [(p, data) for p, data in thumbs if data is not None]
    if thumbs:
        parts.append("<h2>Detection overlays</h2><div class='thumbs'>")
        parts += [_img(data, "image/jpeg", p.name) for p, data in thumbs]
        parts.append("</div>")
    if results.outliers:
        parts.append("<h2>Removed observations (data snooping)</h2>")
        parts.append(tables.html_table(
            ["image", "id", "normalised residual"],
            [[o["image"], o["id"], f"{o['normalized_residual']:.2f}"]
             for o in results.outliers]))
    parts.append("</body></html>")
    return "\n".join(parts)


def write_report(path, results, observations, **kwargs):
    text = build_report(results, observations, **kwargs)
    atomic_write(path, lambda handle: handle.write(text))
    return Path(path)
