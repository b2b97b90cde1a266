"""The calibration room: an axis-aligned box, targets on rings of incidence angle, the truth
camera per image and colour channel.

Targets lie on the ceiling and walls where rays from the central upward station at incidence
0, step, 2 step, ... leave the room (paper section 3.1), each wholly on one face at least d
from its edges and at least `layout.gap` d from its neighbours.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from pipeline.camera import PARAM_INDEX, PARAM_NAMES, Camera, get_projection, parameter_vector
from pipeline.errors import ConfigError
from pipeline.synth.config import PAPER_LENS
from pipeline.synth.stations import make_stations
from pipeline.synth.texture import TargetTexture

# name: (axis, bound index 0 = min / 1 = max). The inward normal points away from the bound.
FACES = {"wall_x_min": (0, 0), "wall_x_max": (0, 1), "wall_y_min": (1, 0),
         "wall_y_max": (1, 1), "floor": (2, 0), "ceiling": (2, 1)}
CHANNELS = ("red", "green", "blue")
GOLDEN_ANGLE_DEG = 137.50776405003785
ALPHA_NUDGES_DEG = (0.0, 0.5, -0.5, 1.0, -1.0, 1.5, -1.5, 2.0, -2.0, 3.0, -3.0)


@dataclass(frozen=True)
class Room:
    lower_m: np.ndarray  # (3,) X, Y, Z minima
    upper_m: np.ndarray

    @classmethod
    def from_config(cls, room):
        lower = np.array([room.x_min_m, room.y_min_m, 0.0])
        upper = np.array([room.x_max_m, room.y_max_m, room.height_m])
        if np.any(upper - lower <= 0.2):
            raise ConfigError("room: each max must exceed its min by more than 0.2 m")
        return cls(lower, upper)

    def exit(self, origin, directions):
        """Exit points (N, 3) and face names of rays from an inside origin."""
        d = np.asarray(directions, float)
        with np.errstate(divide="ignore"):
            t_axes = np.where(d > 0, (self.upper_m - origin) / d,
                              np.where(d < 0, (self.lower_m - origin) / d, np.inf))
        axis = np.argmin(t_axes, axis=-1)
        t = np.take_along_axis(t_axes, axis[..., None], -1)
        hit = origin + t * d
        bound = (d[np.arange(len(d)), axis] > 0).astype(int)
        names = {v: k for k, v in FACES.items()}
        return hit, [names[(int(a), int(b))] for a, b in zip(axis, bound)]

    def frame(self, face):
        """(u, v, n) unit axes of a face: n into the room, v up (walls) or +Y, u = v x n."""
        axis, bound = FACES[face]
        n = np.zeros(3)
        n[axis] = -1.0 if bound else 1.0
        v = np.array([0.0, 1.0, 0.0]) if axis == 2 else np.array([0.0, 0.0, 1.0])
        return np.cross(v, n), v, n


@dataclass(frozen=True)
class Targets:
    """Target ids (strings), disc centres and local frames (N, 3), faces, marker ids (-1:
    uncoded), nominal ring incidence (deg) and roles."""

    ids: tuple
    centre_m: np.ndarray
    u_axis: np.ndarray
    v_axis: np.ndarray
    normal: np.ndarray
    face: tuple
    marker_id: np.ndarray
    ring_deg: np.ndarray
    roles: tuple

    @property
    def coded(self):
        return self.marker_id >= 0

    def __len__(self):
        return len(self.ids)


def ring_counts(layout):
    """Targets per ring: one on the axis, the rest in proportion to the ring's incidence."""
    alphas = np.arange(0.0, layout.max_incidence_deg + 1e-9, layout.ring_step_deg)
    counts = np.zeros(len(alphas), int)
    counts[0] = 1
    rest = layout.n_targets - 1
    if rest > 0 and len(alphas) > 1:
        raw = rest * alphas[1:] / alphas[1:].sum()
        counts[1:] = np.floor(raw)
        order = np.argsort(-(raw - np.floor(raw)), kind="stable")
        counts[1 + order[: rest - counts[1:].sum()]] += 1
    elif rest > 0:
        raise ConfigError("layout: more than one target needs max_incidence_deg >= ring_step_deg")
    return alphas, counts


class _Placer:
    """Greedy placement of target rectangles on faces without overlap."""

    def __init__(self, room, texture, d, gap):
        self.room, self.texture, self.d, self.gap = room, texture, d, gap
        self.boxes = []  # (face, lower, upper)

    def box(self, centre, face, coded):
        u, v, _ = self.room.frame(face)
        u_half, v_min, v_max = self.texture.extent(coded)
        corners = np.array([centre + self.d * (a * u + b * v)
                            for a in (-u_half, u_half) for b in (v_min, v_max)])
        return corners.min(axis=0), corners.max(axis=0)

    def fits(self, centre, face, coded):
        if face == "floor":
            return False
        lower, upper = self.box(centre, face, coded)
        axis = FACES[face][0]
        clearance = np.r_[lower - self.room.lower_m, self.room.upper_m - upper]
        inside = np.delete(clearance, [axis, axis + 3])  # the face's own axis has none
        if np.any(inside < self.d):
            return False
        gap = self.gap * self.d
        return not any(f == face and np.all(lower < up + gap) and np.all(lo < upper + gap)
                       for f, lo, up in self.boxes)

    def add(self, centre, face, coded):
        self.boxes.append((face, *self.box(centre, face, coded)))


def _direction(alpha_deg, azimuth_deg):
    a, t = np.radians(alpha_deg), np.radians(azimuth_deg)
    return np.stack([np.sin(a) * np.cos(t), np.sin(a) * np.sin(t), np.cos(a) * np.ones_like(t)], -1)


def place_targets(cfg, room, texture, origin):
    """Disc centres, faces and ring angles of every target (see module docstring)."""
    layout = cfg.layout
    placer = _Placer(room, texture, cfg.targets.dot_diameter_m, layout.gap)
    alphas, counts = ring_counts(layout)
    placed = []  # (centre, face, ring alpha, coded)
    for ring, (alpha, n) in enumerate(zip(alphas, counts)):
        if n == 0:
            continue
        coded = alpha <= layout.coded_max_incidence_deg + 1e-9
        spacing = 360.0 / n
        # Nudges, tried in order when the nominal spot is taken: along the ring, then across.
        nudges = [(k * s * spacing / 16, da) for da in ALPHA_NUDGES_DEG
                  for k in range(8) for s in (1, -1)]
        phase = GOLDEN_ANGLE_DEG * ring  # no spokes of aligned targets across rings
        for j in range(n):
            for d_az, d_alpha in nudges:
                a = float(np.clip(alpha + d_alpha, 0.0, 89.5))
                hit, faces = room.exit(origin, _direction(a, phase + j * spacing + d_az)[None])
                if placer.fits(hit[0], faces[0], coded):
                    placer.add(hit[0], faces[0], coded)
                    placed.append((hit[0], faces[0], alpha, coded))
                    break
            else:
                raise ConfigError(f"layout: cannot place target {len(placed) + 1} on the "
                                  f"{alpha:g} deg ring without overlap; reduce layout.n_targets, "
                                  "targets.dot_diameter_m or layout.gap")
    return placed


def _targets(cfg, room, texture, origin):
    placed = place_targets(cfg, room, texture, origin)
    layout = cfg.layout
    n_coded = sum(p[3] for p in placed)
    if n_coded > texture.n_markers:
        raise ConfigError(f"layout: {n_coded} coded targets but {cfg.targets.dictionary} has "
                          f"only {texture.n_markers} markers; lower coded_max_incidence_deg")
    if n_coded and layout.first_uncoded_id < n_coded:
        raise ConfigError(f"layout.first_uncoded_id: must be at least {n_coded} (marker ids "
                          f"are 0..{n_coded - 1})")
    ids, markers, next_coded, next_uncoded = [], [], 0, layout.first_uncoded_id
    for _, _, _, coded in placed:
        if coded:
            ids.append(str(next_coded))
            markers.append(next_coded)
            next_coded += 1
        else:
            ids.append(str(next_uncoded))
            markers.append(-1)
            next_uncoded += 1
    frames = [room.frame(p[1]) for p in placed]
    every = layout.check_every
    roles = tuple("check" if every and i % every == every // 2 else "control"
                  for i in range(len(placed)))
    return Targets(tuple(ids), np.array([p[0] for p in placed]),
                   np.array([f[0] for f in frames]), np.array([f[1] for f in frames]),
                   np.array([f[2] for f in frames]), tuple(p[1] for p in placed),
                   np.array(markers, int), np.array([p[2] for p in placed]), roles)


def truth_principal_distance(cam_cfg):
    """c of the truth camera: as configured, else matched to the paper's lens (config help)."""
    if cam_cfg.c is not None:
        return cam_cfg.c
    projection = get_projection(cam_cfg.model)
    ref = get_projection("equisolid").radius(np.radians(60.0), PAPER_LENS["c"])
    c = ref / projection.radius(np.radians(60.0), 1.0)
    half_fov = np.radians(cam_cfg.field_of_view_deg / 2)
    if projection.valid_incidence(half_fov):
        fit = 0.98 * cam_cfg.height_px * cam_cfg.pixel_size_mm / 2
        c = min(c, fit / projection.radius(half_fov, 1.0))
    return float(c)


def _drift(cfg, n_images):
    """Per-image offsets of c, x0, y0 (n, 3), each spanning its configured range."""
    cam = cfg.camera
    if not cam.drift or n_images < 2:
        return np.zeros((n_images, 3))
    u = np.random.default_rng([cfg.seed, 1]).uniform(size=(n_images, 3))
    span = np.ptp(u, axis=0)
    unit = (u - u.min(axis=0)) / np.where(span > 0, span, 1.0) - 0.5
    return unit * np.array([cam.drift_c_mm, cam.drift_x0_mm, cam.drift_y0_mm])


def fold_radius_mm(params):
    """Largest reduced radius (mm) the lens images one-to-one: 0.9 times the first radius
    where r (1 + A1 r^2 + A2 r^4 + A3 r^6) stops growing (inf if it never does). Beyond it
    the polynomial folds back, so the truth camera is not a lens there: it stays dark."""
    a1, a2, a3 = (float(params[PARAM_INDEX[n]]) for n in ("A1", "A2", "A3"))
    roots = np.roots([7 * a3, 5 * a2, 3 * a1, 1.0]) if any((a1, a2, a3)) else []
    s = [r.real for r in np.atleast_1d(roots) if abs(r.imag) < 1e-12 and r.real > 0]
    return 0.9 * float(np.sqrt(min(s))) if s else np.inf  # margin: Newton stays quick


@dataclass(frozen=True)
class Scene:
    """Everything the renderer and the truth files need; image_params (n_images, 10) are the
    green (geometric truth) parameters of each image."""

    config: object
    room: Room
    targets: Targets
    stations: tuple
    texture: TargetTexture
    params: np.ndarray
    image_params: np.ndarray
    fov_half_rad: float
    fold_radius_mm: float
    boards: object = None  # the BoardLayout of survey.sheets (boards.csv), else None

    @property
    def image_names(self):
        return tuple(s.name for s in self.stations)

    def camera(self, index, channel="green"):
        """Truth Camera of image `index`; red and blue scale c by 1 +/- chromatic_aberration."""
        cam = self.config.camera
        params = self.image_params[index].copy()
        scale = self.config.render.chromatic_aberration
        params[0] *= {"red": 1 + scale, "green": 1.0, "blue": 1 - scale}[channel]
        return Camera(cam.model, cam.width_px, cam.height_px, cam.pixel_size_mm, params)


def _sheets(cfg, room, texture):
    """Targets of survey.sheets board sheets and their BoardLayout (pipeline/synth/sheets.py)."""
    from pipeline.synth.sheets import sheet_pages, sheet_targets

    pages = sheet_pages(cfg.survey, cfg.targets.dot_diameter_m, texture.n_markers)
    arrays, layout = sheet_targets(room, pages, np.random.default_rng([cfg.seed, 2]))
    ids, centre, u, v, n, faces, markers = arrays
    return Targets(ids, centre, u, v, n, faces, markers, np.full(len(ids), np.nan),
                   ("control",) * len(ids)), layout


def build_scene(cfg):
    """The Scene of a SynthConfig: room, targets, stations and truth cameras."""
    if cfg.survey.sheets:  # the sheets' targets are smaller: d of the whole block
        from pipeline.synth.sheets import sheet_d_m

        d = sheet_d_m(cfg.survey, cfg.targets.dot_diameter_m)
        cfg = dataclasses.replace(cfg, targets=dataclasses.replace(cfg.targets,
                                                                   dot_diameter_m=d))
    room = Room.from_config(cfg.room)
    texture = TargetTexture(cfg.targets, cfg.room.reflectance)
    stations = make_stations(cfg)
    lo, hi = room.lower_m, room.upper_m
    if np.any(np.array([s.position_m for s in stations]) <= lo) or \
            np.any(np.array([s.position_m for s in stations]) >= hi):
        raise ConfigError("stations: a station lies outside the room; lower stations.offset, "
                          "height_m or height_step_m")
    boards = None
    if cfg.survey.sheets:
        targets, boards = _sheets(cfg, room, texture)
    else:
        targets = _targets(cfg, room, texture, stations[0].position_m)
    values = {name: getattr(cfg.camera, name) for name in PARAM_NAMES if name != "c"}
    params = parameter_vector(values, c=truth_principal_distance(cfg.camera))
    image_params = np.repeat(params[None], len(stations), axis=0)
    image_params[:, [PARAM_INDEX[n] for n in ("c", "x0", "y0")]] += _drift(cfg, len(stations))
    return Scene(cfg, room, targets, stations, texture, params, image_params,
                 float(np.radians(cfg.camera.field_of_view_deg / 2)), fold_radius_mm(params),
                 boards)
