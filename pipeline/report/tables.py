"""Tables of the paper as plain rows, then as markdown, terminal text or HTML.

Comparison rows are dicts with the comparison.csv columns (docs/conventions.md).
"""

import html

from pipeline.camera import EXTERIOR_NAMES, MODEL_NAMES, PARAM_UNITS

COMPARISON_COLUMNS = ("adjustment", "model", "parameter_set", "sigma0_px", "rms_X_mm",
                      "rms_Y_mm", "rms_Z_mm", "converged")
PARAMETER_SETS = ("io", "+A", "+B", "+C")
ADJUSTMENT_TITLES = {
    "resection": "Spatial resection: sigma0 [px] (paper Table 1)",
    "bundle": "Bundle adjustment, one interior orientation: sigma0 [px] / RMS X, Y, Z of object "
              "point std [mm] (paper Tables 3, 4)",
    "bundle_per_image": "Bundle adjustment, image-variant interior orientation: sigma0 [px] / "
                        "RMS X, Y, Z [mm] (paper Tables 5, 6)",
}


def _cell(row, with_rms):
    if row is None:
        return "-"
    if not row["converged"]:
        return "not converged"
    text = f"{row['sigma0_px']:.4f}"
    if with_rms:
        text += f" / {row['rms_X_mm']:.3f}, {row['rms_Y_mm']:.3f}, {row['rms_Z_mm']:.3f}"
    return text


def comparison_grids(rows):
    """{adjustment: (header, body rows)}: parameter sets down, models across, like the paper."""
    grids = {}
    for adjustment in ADJUSTMENT_TITLES:
        subset = [r for r in rows if r["adjustment"] == adjustment]
        if not subset:
            continue
        models = [m for m in MODEL_NAMES if any(r["model"] == m for r in subset)]
        lookup = {(r["model"], r["parameter_set"]): r for r in subset}
        with_rms = adjustment != "resection"
        body = [[pset] + [_cell(lookup.get((m, pset)), with_rms) for m in models]
                for pset in PARAMETER_SETS if any((m, pset) in lookup for m in models)]
        grids[adjustment] = (["parameters"] + models, body)
    return grids


def markdown(header, body):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in body]
    return "\n".join(lines)


def comparison_markdown(rows):
    parts = []
    for adjustment, (header, body) in comparison_grids(rows).items():
        parts.append(f"### {ADJUSTMENT_TITLES[adjustment]}\n\n{markdown(header, body)}\n")
    return "\n".join(parts)


def html_table(header, body, css_class=""):
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in header)
    rows = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>"
                   for row in body)
    return f'<table class="{css_class}"><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>'


def parameter_body(results, image=None):
    """Rows name, value, +/- std, unit (paper Table 2 style); fixed parameters say so."""
    body = []
    for name, value, std, estimated in results.parameter_rows(image):
        body.append([name, f"{value:.6g}", f"{std:.3g}" if estimated else "fixed",
                     PARAM_UNITS[name]])
    return body


def exterior_body(results):
    body = []
    for name, entry in results.images.items():
        body.append([name] + [f"{entry[key].value:.4f} +/- {entry[key].std:.2g}"
                              for key in EXTERIOR_NAMES])
    return body


def correlation_body(results):
    return [[c["a"], c["b"], f"{c['r']:+.3f}"] for c in results.correlations]


def truth_body(results, truth):
    """Rows name, truth, estimate, std, (estimate - truth) / std for the common parameters.

    truth: a synthetic block's truth/camera.json dict (docs/conventions.md).
    """
    body = []
    for name, value, std, estimated in results.parameter_rows():
        true = truth["parameters"].get(name, 0.0)
        ratio = f"{(value - true) / std:+.2f}" if estimated else "fixed"
        body.append([name, f"{true:.6g}", f"{value:.6g}", f"{std:.3g}" if estimated else "-",
                     ratio])
    return body
