"""Image radius and radial distortion of the five projections for one camera (a quick look).

Distortion is taken against the equisolid truth lens: how far each model's ideal image point
lies from where the paper's Nikkor 8 mm actually images a ray, in pixels.
"""

import numpy as np

from pipeline.camera import MODEL_NAMES, get_projection, parameter_vector, project

# The paper's equisolid lens (SPEC section 2): Kodak DCS 14n Pro with Nikkor 8 mm fisheye.
PAPER_LENS = parameter_vector(c=7.9983, x0=-0.1411, y0=-0.0214, A1=0.146e-4, A2=1.845e-6,
                              A3=-5.075e-9)
PIXEL_SIZE_MM = 0.008


def radius_table(angles_deg=tuple(range(0, 91, 10)), params=PAPER_LENS):
    """Rows (alpha_deg, {model: radius_mm or None}) of the ideal radius c * f(alpha)."""
    rows = []
    for alpha in angles_deg:
        radii = {}
        for name in MODEL_NAMES:
            projection = get_projection(name)
            ok = projection.valid_incidence(np.radians(alpha))
            radii[name] = float(projection.radius(np.radians(alpha), params[0])) if ok else None
        rows.append((alpha, radii))
    return rows


def true_radius(alpha_deg, params=PAPER_LENS):
    """Radius from the principal point at which the paper's lens images a ray (mm)."""
    a = np.radians(alpha_deg)
    xy, _ = project("equisolid", np.array([np.sin(a), 0.0, -np.cos(a)]), params)
    return float(xy[0] - params[1])


def format_table(rows):
    head = "| alpha deg | " + " | ".join(f"{m} r mm (d px)" for m in MODEL_NAMES) + " |"
    lines = [head, "|" + "---|" * (len(MODEL_NAMES) + 1)]
    for alpha, radii in rows:
        truth = true_radius(alpha)
        cells = []
        for name in MODEL_NAMES:
            r = radii[name]
            cells.append("-" if r is None else f"{r:7.3f} ({(r - truth) / PIXEL_SIZE_MM:+8.1f})")
        lines.append(f"| {alpha:3d} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main():
    print("Ideal image radius r(alpha) of each model at c = 7.9983 mm, and (in brackets) its")
    print("difference from the paper's equisolid lens with A1-A3, in 8 um pixels:\n")
    print(format_table(radius_table()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
