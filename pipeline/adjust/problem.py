"""Parameter layout of one adjustment: which unknowns exist and where they sit.

Unknowns are ordered [exterior 6 per image | camera parameters | object points 3 each]. The
first two groups form the small "reduced" system that stays after the object points are
eliminated (normal.py). Every image has the same local column set: its 6 exterior unknowns and
the k estimated camera parameters; `cols[a]` maps them to the reduced system, so common,
per-image and Maas-style (per_image_io) interior orientation differ only in `cam_index`.
"""

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from pipeline.adjust import flex, rigid
from pipeline.adjust.pairs import PairPlan, build_plan
from pipeline.adjust.sums import IndexSums
from pipeline.camera import PARAM_INDEX, PARAM_NAMES
from pipeline.orient.geometry import rotation_from_vector

PER_IMAGE_IO = ("c", "x0", "y0")


@dataclass(frozen=True)
class Layout:
    model: str
    sensor: tuple              # (width_px, height_px, pixel_size_mm)
    mode: str                  # resection | bundle
    datum: str                 # free | control
    interior: str              # common | per_image | per_image_io
    images: tuple              # names, index a
    point_ids: tuple           # names, index p
    roles: tuple               # per point: control | check | tie
    obs_image: np.ndarray      # (N,) image index, observations sorted by image
    obs_point: np.ndarray      # (N,) point index
    obs_source: np.ndarray     # (N,) row of the observation in the caller's Observations
    uv_px: np.ndarray          # (N, 2)
    sigma_px: np.ndarray       # (N, 2)
    point_free: np.ndarray     # (P,) the point's coordinates are unknowns
    point_sigma_m: np.ndarray  # (P, 3) prior sigma of weighted control points, NaN = none
    point_reference: np.ndarray  # (P, 3) reference coordinates (start values), NaN = none
    in_datum: np.ndarray       # (P,) carries the inner constraints (free network)
    estimated: tuple           # estimated camera parameter names, PARAM_NAMES order
    cam_index: np.ndarray      # (n_images, k) camera unknown of each estimated parameter
    cam_labels: tuple          # (name, image or None) of each camera unknown
    starts: np.ndarray         # (n_images + 1,) first observation of each image
    plan: PairPlan             # image pairs sharing free points (pairs.py)
    # Rigid boards (pipeline/adjust/rigid.py): board index of each point, -1 none; their pose
    # unknowns follow the camera parameters in cam_index / cam_labels.
    point_board: np.ndarray = None
    board_names: tuple = ()
    # Board flex (pipeline/adjust/flex.py): a flex.FlexLayout, its k1, k2 unknowns last.
    flex: object = None

    @cached_property
    def point_sums(self):
        """Weighted sums per point over its observations (sums.IndexSums), built once."""
        return IndexSums(self.obs_point, self.n_points)

    @property
    def n_images(self):
        return len(self.images)

    @property
    def n_points(self):
        return len(self.point_ids)

    @property
    def n_cam(self):
        return len(self.cam_labels)

    @property
    def n_reduced(self):
        return 6 * self.n_images + self.n_cam

    @property
    def est_index(self):
        return np.array([PARAM_INDEX[n] for n in self.estimated], dtype=int)

    @property
    def cols(self):
        """(n_images, 6 + k) reduced-system column of each image's local unknowns."""
        ext = 6 * np.arange(self.n_images)[:, None] + np.arange(6)
        return np.concatenate([ext, 6 * self.n_images + self.cam_index], axis=1)

    @property
    def shared_local(self):
        """(k,) mask of the local columns that are the same unknown in every image (the
        camera parameters of a common interior orientation)."""
        common = np.array([self.cam_labels[c][1] is None for c in self.cam_index[0]], bool) \
            if self.n_images else np.zeros(len(self.estimated), bool)
        return np.concatenate([np.zeros(6, bool), common])

    @property
    def own_cols(self):
        """(n_images, ko) reduced-system columns of each image's own local unknowns."""
        return self.cols[:, ~self.shared_local]

    @property
    def shared_cols(self):
        """(g,) reduced-system columns of the shared unknowns."""
        return self.cols[0, self.shared_local] if self.n_images else np.zeros(0, int)

    @property
    def weighted(self):
        return np.isfinite(self.point_sigma_m).all(1)

    @property
    def datum_defect(self):
        return 7 if self.datum == "free" and self.mode == "bundle" else 0

    def n_unknowns(self):
        return self.n_reduced + 3 * int(self.point_free.sum())

    def n_equations(self):
        return 2 * len(self.obs_image) + 3 * int(self.weighted.sum())


def camera_unknowns(interior, estimated, images):
    """cam_index (n_images, k) and labels for an interior orientation mode."""
    n, k = len(images), len(estimated)
    if interior == "common":
        per_image = np.zeros(k, bool)
    elif interior == "per_image":
        per_image = np.ones(k, bool)
    else:
        per_image = np.array([name in PER_IMAGE_IO for name in estimated], bool)
    index = np.zeros((n, k), dtype=int)
    labels = [(name, None) for name, own in zip(estimated, per_image) if not own]
    index[:, ~per_image] = np.arange(len(labels))
    for a, image in enumerate(images):
        own = [(name, image) for name, o in zip(estimated, per_image) if o]
        index[a, per_image] = len(labels) + np.arange(len(own))
        labels.extend(own)
    return index, tuple(labels)


def build_layout(model, sensor, settings, images, point_ids, roles, obs_image, obs_point,
                 obs_source, uv_px, sigma_px, point_reference, point_sigma_m):
    """Layout from cleaned observations (every index valid); observations are sorted here."""
    order = np.lexsort((obs_point, obs_image))
    obs_image, obs_point = obs_image[order], obs_point[order]
    n_img, n_pts = len(images), len(point_ids)
    roles = tuple(roles)
    has_ref = np.isfinite(point_reference).all(1)
    if settings.mode == "resection":
        control = has_ref  # every reference point (check points were left out before)
    elif settings.datum == "control":
        control = np.array([r == "control" for r in roles]) & has_ref
    else:
        control = np.zeros(n_pts, bool)  # free network: reference coordinates start values only
    weighted = control & np.isfinite(point_sigma_m).all(1)
    point_free = ~control | weighted
    sigma = np.where(weighted[:, None], point_sigma_m, np.nan)
    in_datum = has_ref & (settings.mode == "bundle") & (settings.datum == "free")
    estimated = tuple(n for n in PARAM_NAMES if n in settings.parameters)
    cam_index, labels = camera_unknowns(settings.interior, estimated, images)
    starts = np.searchsorted(obs_image, np.arange(n_img + 1))
    return Layout(model, tuple(sensor), settings.mode, settings.datum, settings.interior,
                  tuple(images), tuple(point_ids), roles, obs_image, obs_point,
                  np.asarray(obs_source)[order], np.asarray(uv_px)[order],
                  np.asarray(sigma_px)[order], point_free, sigma, point_reference, in_datum,
                  estimated, cam_index, labels, starts,
                  build_plan(obs_image, obs_point, point_free, n_img))


def with_parameters(layout, names, interior="common"):
    """The layout estimating only the camera parameters `names` (a start-value stage)."""
    estimated = tuple(n for n in PARAM_NAMES if n in names)
    cam_index, labels = camera_unknowns(interior, estimated, layout.images)
    if layout.board_names:
        cam_index, labels = rigid.extend_unknowns(cam_index, labels, layout.board_names)
    # Board flex stays at its start (0) in a start-value stage: a bend fitted before the
    # distortion is would absorb it and can lead into a false minimum (flex.py).
    return replace(layout, estimated=estimated, interior=interior, cam_index=cam_index,
                   cam_labels=labels, flex=None)


def subset_layout(layout, keep):
    """The layout without the observations where `keep` is False (after data snooping)."""
    keep = np.asarray(keep, bool)
    obs_image, obs_point = layout.obs_image[keep], layout.obs_point[keep]
    return replace(layout, obs_image=obs_image, obs_point=obs_point,
                   obs_source=layout.obs_source[keep], uv_px=layout.uv_px[keep],
                   sigma_px=layout.sigma_px[keep],
                   starts=np.searchsorted(obs_image, np.arange(layout.n_images + 1)),
                   plan=build_plan(obs_image, obs_point, layout.point_free, layout.n_images))


def point_subset(layout, points):
    """The layout of only the observations of `points` (sorted point indices), renumbered."""
    new = np.full(layout.n_points, -1)
    new[points] = np.arange(len(points))
    keep = new[layout.obs_point] >= 0
    obs_image, obs_point = layout.obs_image[keep], new[layout.obs_point[keep]]
    point_free = layout.point_free[points]
    return replace(layout, point_ids=tuple(layout.point_ids[p] for p in points),
                   roles=tuple(layout.roles[p] for p in points), obs_image=obs_image,
                   obs_point=obs_point, obs_source=layout.obs_source[keep],
                   uv_px=layout.uv_px[keep], sigma_px=layout.sigma_px[keep],
                   point_free=point_free, point_sigma_m=layout.point_sigma_m[points],
                   point_reference=layout.point_reference[points],
                   in_datum=layout.in_datum[points],
                   point_board=None if layout.point_board is None else layout.point_board[points],
                   flex=None if layout.flex is None else layout.flex.subset(points),
                   starts=np.searchsorted(obs_image, np.arange(layout.n_images + 1)),
                   plan=build_plan(obs_image, obs_point, point_free, layout.n_images))


@dataclass(frozen=True)
class State:
    """Current estimate: rotations (n, 3, 3), centres (n, 3) m, params (n, 10), points (P, 3) m;
    flex (n_flex, 2) m the k1, k2 of flexed boards (pipeline/adjust/flex.py), else None."""

    rotation: np.ndarray
    centre: np.ndarray
    params: np.ndarray
    points: np.ndarray
    flex: np.ndarray = None

    def updated(self, layout, step_reduced, step_points):
        n = layout.n_images
        ext = step_reduced[:6 * n].reshape(n, 6)
        params = self.params.copy()
        k = len(layout.estimated)
        params[:, layout.est_index] += step_reduced[6 * n:][layout.cam_index[:, :k]]
        points = self.points + np.where(layout.point_free[:, None], step_points, 0.0)
        if layout.board_names:
            points = rigid.moved(layout, self.points, points, step_reduced)
        values = self.flex
        if layout.flex is not None:
            points, values = flex.moved(layout, points, values, step_reduced)
        return State(self.rotation @ rotation_from_vector(ext[:, 3:]), self.centre + ext[:, :3],
                     params, points, values)

    def transformed(self, scale, rotation, translation):
        """The same block after X -> s R X + t: projections are unchanged."""
        return State(rotation @ self.rotation, scale * self.centre @ rotation.T + translation,
                     self.params, scale * self.points @ rotation.T + translation,
                     None if self.flex is None else scale * self.flex)
