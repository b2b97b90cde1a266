"""Synthetic room blocks with known truth, the one set of observations every calibrator gets.

Targets on the ceiling and the four walls of a 4 x 5 x 3 m room (no floor: it is where the
tripod stands), ten fisheye stations inside looking up, sideways and obliquely. Observations
are exact projections through pipeline.camera plus Gaussian noise; a random ~15 % of the
points is held out: never given to any fit, kept with their exact (noise-free) projections to
measure how well a calibration predicts points it has not seen.

`planar_views` cuts the same observations into the planar "boards" that OpenCV's calibrators
need: every face of the room seen in an image becomes its own view with 2D face coordinates.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.camera import (
    PAPER_LENS,
    Camera,
    angles_from_matrix,
    incidence_angle,
    parameter_vector,
    rotation_matrix,
)
from pipeline.io import Observations, Reference

ROOM_M = (4.0, 5.0, 3.0)
SENSOR = (4500, 3000, 0.008)  # W, H px and pitch mm of the paper's Kodak DCS 14n Pro
NOMINAL_C_MM = 8.0            # what the lens barrel says: every calibrator starts from it
PAPER_PARAMS = PAPER_LENS


@dataclass(frozen=True)
class ScenarioSpec:
    """A truth lens: model, parameters (our units) and the field of view it images."""

    name: str
    model: str
    params: dict
    fov_deg: float


SCENARIOS = {
    spec.name: spec
    for spec in (
        ScenarioSpec("equisolid 180", "equisolid", PAPER_PARAMS, 180.0),
        # c chosen so that 90 degrees images at about the same radius as the paper's lens.
        ScenarioSpec("equidistant 180", "equidistant", dict(PAPER_PARAMS, c=7.2), 180.0),
        # Shorter c, so the whole 190-degree image circle (r ~ 11 mm) fits the 24 mm height.
        ScenarioSpec("equisolid 190", "equisolid", dict(PAPER_PARAMS, c=7.3), 190.0),
    )
}

# Faces: name, axis index, coordinate, inward normal. Wall targets span 0.3..2.8 m height.
FACES = (
    ("ceiling", 2, ROOM_M[2], (0.0, 0.0, -1.0)),
    ("wall X=0", 0, 0.0, (1.0, 0.0, 0.0)),
    ("wall X=4", 0, ROOM_M[0], (-1.0, 0.0, 0.0)),
    ("wall Y=0", 1, 0.0, (0.0, 1.0, 0.0)),
    ("wall Y=5", 1, ROOM_M[1], (0.0, -1.0, 0.0)),
)
GRID_SPACING_M = 0.45
MAX_GRAZING_DEG = 80.0  # targets seen flatter than this from their normal are not measurable

# Stations: position (m), viewing direction, roll about the axis (deg).
STATIONS = (
    ((2.0, 2.5, 1.2), (0.0, 0.0, 1.0), 0.0),
    ((1.5, 3.2, 1.4), (0.0, 0.0, 1.0), 90.0),
    ((2.6, 1.8, 1.0), (0.2, 0.1, 1.0), 200.0),
    ((2.0, 2.0, 1.5), (0.0, 1.0, 0.0), 0.0),
    ((2.2, 3.0, 1.5), (0.0, -1.0, 0.0), 90.0),
    ((1.5, 2.5, 1.3), (1.0, 0.0, 0.36), 0.0),
    ((2.5, 2.5, 1.6), (-1.0, 0.0, 0.58), -45.0),
    ((1.2, 1.2, 1.4), (1.0, 1.0, 0.8), 0.0),
    ((2.8, 3.8, 1.2), (-1.0, -1.0, 0.5), 30.0),
    ((2.0, 4.0, 1.7), (0.3, -1.0, 1.5), 150.0),
)


@dataclass(frozen=True)
class Scenario:
    """One synthetic block. Index arrays refer to `points` and `exteriors`.

    fit_*: the noisy observations given to every calibrator (also as `observations`);
    held_*: exact projections of the held-out points, never given to any fit.
    """

    spec: ScenarioSpec
    seed: int
    truth: Camera
    exteriors: np.ndarray      # (n_images, 6) m, rad
    points: np.ndarray         # (n_points, 3) m
    face: np.ndarray           # (n_points,) index into FACES
    held_out: np.ndarray       # (n_points,) bool
    image_names: tuple
    point_ids: tuple
    fit_image: np.ndarray
    fit_point: np.ndarray
    fit_uv: np.ndarray         # noisy, px
    fit_incidence_deg: np.ndarray
    held_image: np.ndarray
    held_point: np.ndarray
    held_uv: np.ndarray        # exact, px
    noise_px: float

    @property
    def observations(self):
        n = len(self.fit_image)
        return Observations(tuple(self.image_names[i] for i in self.fit_image),
                            tuple(self.point_ids[j] for j in self.fit_point), self.fit_uv.copy(),
                            np.full((n, 2), np.nan), {})

    @property
    def reference(self):
        """The known 3D points of the fit (control, fixed): never the held-out ones."""
        keep = np.flatnonzero(~self.held_out)
        return Reference(tuple(self.point_ids[j] for j in keep), self.points[keep].copy(),
                         np.full((len(keep), 3), np.nan), ("control",) * len(keep))


def face_frame(face_index):
    """Origin (3,) and E (3, 3) with columns e1, e2, n (right-handed, n into the room):
    face coordinates are E^T (X - origin), the third one 0 on the face."""
    _, axis, coord, normal = FACES[face_index]
    n = np.asarray(normal)
    e1 = np.array([1.0, 0.0, 0.0]) if axis == 2 else np.array([0.0, 0.0, 1.0])
    e2 = np.cross(n, e1)
    origin = np.zeros(3)
    origin[axis] = coord
    return origin, np.stack([e1, e2, n], axis=1)


def room_points(rng):
    """Jittered grids on the ceiling and walls: (N, 3) points and (N,) face indices."""
    points, faces = [], []
    for k, (_, axis, coord, _) in enumerate(FACES):
        free = [a for a in range(3) if a != axis]
        lo = np.array([0.2 if a != 2 else 0.3 for a in free])
        hi = np.array([ROOM_M[a] - (0.2 if a != 2 else 0.2) for a in free])
        axes = [np.arange(lo[i], hi[i] + 1e-9, GRID_SPACING_M) for i in range(2)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 2)
        grid += rng.uniform(-0.1, 0.1, grid.shape)
        xyz = np.empty((len(grid), 3))
        xyz[:, free] = grid
        xyz[:, axis] = coord
        points.append(xyz)
        faces.append(np.full(len(grid), k))
    return np.concatenate(points), np.concatenate(faces)


def look_exterior(position, direction, roll_deg):
    """Exterior (6,) of a camera at `position` whose axis (-z) points along `direction`."""
    back = -np.asarray(direction, float) / np.linalg.norm(direction)
    up = np.array([0.0, 0.0, 1.0]) if abs(back[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(up, back)
    x /= np.linalg.norm(x)
    base = np.stack([x, np.cross(back, x), back], axis=1)
    c, s = np.cos(np.radians(roll_deg)), np.sin(np.radians(roll_deg))
    rot = base @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.concatenate([position, angles_from_matrix(rot)])


def visible(truth, exteriors, points, face, fov_deg):
    """uv (n_img, n_pt, 2) exact projections, incidence (deg) and the mask of measurable points:
    inside the field of view, on the sensor, and not seen at a grazing angle."""
    rot = rotation_matrix(exteriors[:, 3:])                          # (I, 3, 3)
    delta = points[None] - exteriors[:, None, :3]                    # (I, P, 3)
    cam = np.einsum("ikj,ipk->ipj", rot, delta)                      # R^T (X - X0)
    alpha = np.degrees(incidence_angle(cam))
    uv, ok = truth.project_px(cam)
    normals = np.array([FACES[k][3] for k in face])
    dist = np.linalg.norm(delta, axis=-1)
    facing = -(delta * normals[None]).sum(-1) / dist
    ok &= (alpha < fov_deg / 2) & (facing > np.cos(np.radians(MAX_GRAZING_DEG)))
    return uv, alpha, ok


def make_scenario(name, seed, noise_px=0.1, held_out_fraction=0.15, n_stations=None):
    """The block `name` (a key of SCENARIOS) for `seed`; `n_stations` keeps the first ones."""
    spec = SCENARIOS[name]
    rng = np.random.default_rng(seed)
    truth = Camera(spec.model, *SENSOR, parameter_vector(spec.params))
    points, face = room_points(rng)
    exteriors = np.array([look_exterior(*s) for s in STATIONS[:n_stations]])
    uv, alpha, ok = visible(truth, exteriors, points, face, spec.fov_deg)
    held_out = rng.random(len(points)) < held_out_fraction
    img, pt = np.nonzero(ok)
    fit = ~held_out[pt]
    noisy = uv[img[fit], pt[fit]] + rng.normal(0.0, noise_px, (int(fit.sum()), 2))
    return Scenario(
        spec=spec, seed=seed, truth=truth, exteriors=exteriors, points=points, face=face,
        held_out=held_out, image_names=tuple(f"st{i:02d}" for i in range(len(exteriors))),
        point_ids=tuple(f"T{j:04d}" for j in range(len(points))),
        fit_image=img[fit], fit_point=pt[fit], fit_uv=noisy,
        fit_incidence_deg=alpha[img[fit], pt[fit]],
        held_image=img[~fit], held_point=pt[~fit], held_uv=uv[img[~fit], pt[~fit]],
        noise_px=noise_px)


@dataclass(frozen=True)
class PlanarView:
    """One face of the room seen in one image, as a planar calibration board."""

    image: int
    face: int
    points: np.ndarray      # indices into Scenario.points
    board_xyz: np.ndarray   # (N, 3) face coordinates, z = 0
    uv_px: np.ndarray       # (N, 2)


def board_coordinates(points, face_index):
    origin, frame = face_frame(face_index)
    xyz = (points - origin) @ frame
    xyz[:, 2] = 0.0  # exactly on the face; removes rounding noise
    return xyz


def planar_views(scenario, min_points=8, max_incidence_deg=None):
    """The fit observations grouped by (image, face), each group with >= min_points points.

    Observations at max_incidence_deg or more are left out (cv2.fisheye cannot take rays at
    90 degrees or beyond). Returns the views and the number of observations left out: by the
    incidence limit, and by groups too small to be a view.
    """
    keep = np.ones(len(scenario.fit_image), bool)
    if max_incidence_deg is not None:
        keep = scenario.fit_incidence_deg < max_incidence_deg
    dropped_incidence = int((~keep).sum())
    views, dropped_small = [], 0
    face_of = scenario.face[scenario.fit_point]
    for i in range(len(scenario.exteriors)):
        for k in range(len(FACES)):
            sel = np.flatnonzero(keep & (scenario.fit_image == i) & (face_of == k))
            if len(sel) < min_points:
                dropped_small += len(sel)
                continue
            pts = scenario.fit_point[sel]
            views.append(PlanarView(i, k, pts, board_coordinates(scenario.points[pts], k),
                                    scenario.fit_uv[sel]))
    return views, {"incidence": dropped_incidence, "small views": dropped_small}
