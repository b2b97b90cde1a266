"""From observations.csv and reference.csv to a checked Layout and start values.

Bad input is an InputError naming the image and id; what can be left out without changing the
meaning of the adjustment is left out with a warning that names it (unknown ids in a
resection, images that cannot be oriented in a bundle, points the model cannot image from
the start orientation, e.g. behind a perspective camera, points with a single ray). Coincident
reference points, collinear control, NaN, duplicates and missing redundancy are errors.
"""

import logging
import math
from itertools import repeat

import numpy as np

from pipeline.adjust.problem import PER_IMAGE_IO, State, build_layout
from pipeline.camera import (
    incidence_angle,
    nominal_camera,
    rotation_matrix,
)
from pipeline.errors import InputError
from pipeline.orient.resect_many import resect_many
from pipeline.orient.resection import forward_intersection

log = logging.getLogger(__name__)
START_THRESHOLD = 0.05  # RANSAC gate of the start resections, of the sensor diagonal
# The start resections use at most this many points per image, spread over the sensor
# (RANSAC, refinement, inliers; resect_many.py): the bundle re-estimates every exterior
# anyway, and a pose from 100 well-spread points is far inside its convergence range.
START_POINTS = 100
# ... and only to a relative decrease of the cost of 1e-6: the bundle refines them anyway.
START_REFINE_TOL = 1e-6


def _names(items, limit=5):
    items = list(items)
    more = f" and {len(items) - limit} more" if len(items) > limit else ""
    return ", ".join(map(str, items[:limit])) + more


class Warnings(list):
    def add(self, message):
        log.warning(message)
        self.append(message)


def _check_observations(obs, settings):
    if len(obs) == 0:
        raise InputError("no observations; check input.observations")
    bad = ~np.isfinite(obs.uv_px).all(1)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"image {obs.images[i]}: point {obs.ids[i]} has non-finite u, v")
    sigma = np.where(np.isfinite(obs.sigma_px), obs.sigma_px, settings.sigma_px)
    if (sigma <= 0).any():
        i = int(np.flatnonzero((sigma <= 0).any(1))[0])
        raise InputError(f"image {obs.images[i]}: point {obs.ids[i]} has su, sv <= 0")
    return sigma


def _check_duplicates(obs, key):
    """InputError naming the first observation (in input order) of an (image, point) pair
    seen before; key (N,) is an integer code of the pair."""
    order = np.argsort(key, kind="stable")
    again = order[1:][key[order][1:] == key[order][:-1]]
    if len(again):
        i = int(again.min())
        raise InputError(f"image {obs.images[i]}: point {obs.ids[i]} is observed twice; keep one")


def _off_sensor(obs, camera_cfg):
    """Image points beyond the sensor's pixel area (not observed: docs/conventions.md)."""
    u, v = obs.uv_px[:, 0], obs.uv_px[:, 1]
    return ((u < -0.5) | (u > camera_cfg.width_px - 0.5)
            | (v < -0.5) | (v > camera_cfg.height_px - 0.5))


def min_points(settings):
    """Image points an image needs: 2 equations each for 6 + its own camera unknowns, with
    redundancy, and at least 4 for an unambiguous resection."""
    if settings.interior == "per_image" or settings.mode == "resection":
        own = len(settings.parameters)
    elif settings.interior == "per_image_io":
        own = sum(n in PER_IMAGE_IO for n in settings.parameters)
    else:
        own = 0
    return max(4, math.floor((6 + own) / 2) + 1)


def _images(obs, settings):
    names = obs.image_names()
    if settings.mode == "resection" and len(names) != 1:
        raise InputError(f"mode resection needs the observations of one image, found "
                         f"{len(names)} ({_names(names)}); filter observations.csv to one "
                         "image or use mode bundle")
    if settings.mode == "bundle" and len(names) < 2:
        raise InputError(f"mode bundle needs at least 2 images, found {_names(names)}; "
                         "use mode resection for one image")
    return names


def _codes(keys, index):
    """(N,) int array of index[key] for each key, -1 where absent."""
    return np.fromiter(map(index.get, keys, repeat(-1)), np.int64, len(keys))


def _start_exteriors(uv, img_code, ref_code, usable, reference, names, camera, initial, rng,
                     warnings, mode):
    """Exteriors {name: (6,)} by robust resection of each image's reference points."""
    gate = START_THRESHOLD * math.hypot(camera.width_px, camera.height_px)
    rows = np.flatnonzero(usable & (ref_code >= 0))
    rows = rows[np.argsort(img_code[rows], kind="stable")]  # grouped by image, input order
    bounds = np.searchsorted(img_code[rows], np.arange(len(names) + 1))
    given = [initial is not None and name in initial for name in names]
    # the images without given start values, resected together (resect_many.py)
    todo = [a for a, g in enumerate(given) if not g]
    mine = np.concatenate([rows[bounds[a]:bounds[a + 1]] for a in todo] + [[]]).astype(int)
    sizes = np.array([bounds[a + 1] - bounds[a] for a in todo], int)
    found = dict(zip(todo, resect_many(uv[mine], reference.xyz_m[ref_code[mine]],
                                       np.concatenate([[0], np.cumsum(sizes)]), camera, rng,
                                       gate, START_POINTS, START_REFINE_TOL)))
    exteriors = {}
    for a, name in enumerate(names):
        if given[a]:
            exteriors[name] = np.asarray(initial[name], float)
            continue
        est = found[a]
        if not est.ok:
            if mode == "resection":
                raise InputError(f"image {name}: no start orientation: {est.message}")
            warnings.add(f"image {name}: left out, no start orientation ({est.message})")
            continue
        exteriors[name] = est.exterior
    return exteriors


def prepare(observations, reference, camera_cfg, settings, initial=None, rng=None):
    """(Layout, start State, warnings) for adjust(); see the module docstring."""
    rng = np.random.default_rng(0) if rng is None else rng
    warnings = Warnings()
    sigma = _check_observations(observations, settings)
    names = _images(observations, settings)
    obs = observations
    # Names as integer codes once; everything below is array work.
    img_code = _codes(obs.images, {n: a for a, n in enumerate(names)})
    all_ids = list(dict.fromkeys(obs.ids))  # first-seen order
    pid_code = _codes(obs.ids, dict(zip(all_ids, range(len(all_ids)))))
    _check_duplicates(obs, img_code * len(all_ids) + pid_code)
    ref_code = _codes(all_ids, reference.index())[pid_code]  # one look-up per point
    point_ref = np.full(len(all_ids), -1)
    point_ref[pid_code] = ref_code
    ref_roles = np.array(reference.roles, dtype=object)
    keep = np.ones(len(obs), bool)
    in_ref = ref_code >= 0
    if not in_ref.all():
        unknown = sorted(all_ids[p] for p in np.flatnonzero(point_ref < 0))
        if settings.mode == "resection":
            warnings.add(f"ids not in reference.csv left out: {_names(unknown)}")
            keep &= in_ref
        else:
            warnings.add(f"ids not in reference.csv adjusted as tie points (start values by "
                         f"forward intersection): {_names(unknown)}")
    off = _off_sensor(obs, camera_cfg)
    if off.any():
        pairs = [f"{obs.images[k]}/{obs.ids[k]}" for k in np.flatnonzero(off)]
        warnings.add(f"{int(off.sum())} observations outside the "
                     f"{camera_cfg.width_px} x {camera_cfg.height_px} px sensor left out: "
                     f"{_names(pairs)}; check camera.width_px / height_px")
        keep &= ~off
    _check_coincident(reference, np.unique(ref_code[in_ref]))
    if settings.mode == "resection":
        checks = in_ref & (ref_roles[ref_code] == "check")
        if checks.any():
            warnings.add(f"resection: {int(checks.sum())} check-point observations not used")
        keep &= ~checks
    camera = nominal_camera(camera_cfg)
    start = None if initial is None else dict(initial.get("exteriors", {}))
    exteriors = _start_exteriors(obs.uv_px, img_code, ref_code, keep, reference, names, camera,
                                 start, rng, warnings, settings.mode)
    _check_oriented(exteriors, names, obs, camera_cfg, settings, warnings)
    oriented = np.array([n in exteriors for n in names], bool)
    keep &= oriented[img_code]
    obs_image = np.where(oriented[img_code], np.cumsum(oriented)[img_code] - 1, -1)
    names = [n for n in names if n in exteriors]
    # Points in first-seen order among the kept observations.
    used, first = np.unique(pid_code[keep], return_index=True)
    used = used[np.argsort(first)]
    point_code = np.full(len(all_ids), -1)
    point_code[used] = np.arange(len(used))
    obs_point = point_code[pid_code]
    point_ids = [all_ids[p] for p in used]
    rot = rotation_matrix(np.array([exteriors[n][3:] for n in names]).reshape(-1, 3))
    centre = np.array([exteriors[n][:3] for n in names]).reshape(-1, 3)
    refp = point_ref[used]
    has = refp >= 0
    xyz = np.full((len(point_ids), 3), np.nan)
    psig = np.full((len(point_ids), 3), np.nan)
    xyz[has] = reference.xyz_m[refp[has]]
    psig[has] = reference.sigma_m[refp[has]]
    keep = _drop_unimageable(obs, keep, obs_image, obs_point, xyz, rot, centre, camera, names,
                             point_ids, warnings)
    points = _tie_points(obs, keep, obs_image, obs_point, xyz, rot, centre, camera, point_ids,
                         warnings)
    keep &= np.isfinite(points[np.maximum(obs_point, 0)]).all(1)
    control_ok = has & (ref_roles[np.maximum(refp, 0)] == "control")
    keep = _enough_rays(keep, obs_image, obs_point, settings, names, point_ids, control_ok,
                        warnings)
    rows = np.flatnonzero(keep)
    used_img, obs_img = np.unique(obs_image[rows], return_inverse=True)
    used_pt, obs_pt = np.unique(obs_point[rows], return_inverse=True)
    names = [names[a] for a in used_img]
    point_roles = np.where(has, ref_roles[np.maximum(refp, 0)], "tie")[used_pt]
    point_ids = [point_ids[p] for p in used_pt]
    layout = build_layout(
        camera_cfg.model, (camera_cfg.width_px, camera_cfg.height_px, camera_cfg.pixel_size_mm),
        settings, names, point_ids, list(point_roles), obs_img,
        obs_pt, rows, obs.uv_px[rows], sigma[rows], xyz[used_pt], psig[used_pt])
    start_params = (initial or {}).get("params", {})
    params = np.array([start_params.get(n, camera.params) for n in names], float)
    state = State(rot[used_img], centre[used_img], params, points[used_pt])
    _check_solvable(layout, settings)
    return layout, state, warnings


def _check_oriented(exteriors, names, obs, camera_cfg, settings, warnings):
    """Too few images with a start orientation for the mode: an error naming the first reason
    and where the observations lie on the sensor. Every resection failing at once points at
    the camera config (sensor size, pixel size, c, model) contradicting the measurements, so
    it is bad input (exit 2) rather than weak geometry."""
    need = 2 if settings.mode == "bundle" else 1
    if len(exteriors) >= need:
        return
    u, v = obs.uv_px[:, 0], obs.uv_px[:, 1]
    reasons = [w for w in warnings if "no start orientation" in w][:1]
    first = f" ({reasons[0].replace('left out, ', '')[:120]})" if reasons else ""
    raise InputError(
        f"{len(exteriors)} of {len(names)} images got a start orientation, {settings.mode} "
        f"needs {need}{first}; the observations span u {u.min():.0f}..{u.max():.0f}, "
        f"v {v.min():.0f}..{v.max():.0f} px of the {camera_cfg.width_px} x "
        f"{camera_cfg.height_px} px sensor: check camera width_px, height_px, pixel_size_mm, "
        "c_mm and model")


def _check_coincident(reference, pick):
    """Different observed ids (reference rows `pick`) at the same reference coordinates
    (within 0.1 mm): a typo that would make one of them a gross error of object space."""
    if len(pick) < 2:
        return
    key = np.round(reference.xyz_m[pick] / 1e-4)
    order = np.lexsort(key.T[::-1])  # a sort of rows (np.unique(axis=0) is several x slower)
    equal = (key[order[1:]] == key[order[:-1]]).all(1)
    if equal.any():
        first = min(order[1:][equal].min(), order[:-1][equal].min())
        same = [reference.ids[pick[i]] for i in np.flatnonzero((key == key[first]).all(1))]
        raise InputError(f"reference points {', '.join(same)} have the same coordinates; "
                         "fix reference.csv")


def _drop_unimageable(obs, keep, obs_image, obs_point, xyz, rot, centre, camera, names,
                      point_ids, warnings):
    """Leave out points the model cannot image from the start pose (perspective: behind it)."""
    rows = np.flatnonzero(keep & np.isfinite(xyz[np.maximum(obs_point, 0)]).all(1))
    a, p = obs_image[rows], obs_point[rows]
    p_cam = np.einsum("nji,nj->ni", rot[a], xyz[p] - centre[a])
    _, valid = camera.project_mm(p_cam)
    bad = rows[~valid]
    if len(bad):
        limit = np.degrees(incidence_angle(p_cam[~valid])).min()
        listed = _names(f"{names[obs_image[i]]}/{point_ids[obs_point[i]]}" for i in bad)
        warnings.add(f"{len(bad)} observations outside the {camera.model} model's field "
                     f"(incidence >= {limit:.0f} deg) left out: {listed}")
        keep = keep.copy()
        keep[bad] = False
    return keep


def _tie_points(obs, keep, obs_image, obs_point, xyz, rot, centre, camera, point_ids,
                warnings):
    """Start values of points without reference coordinates by forward intersection."""
    points = xyz.copy()
    missing = ~np.isfinite(xyz).all(1)
    rows = np.flatnonzero(keep & missing[np.maximum(obs_point, 0)])
    if not len(rows):
        return points
    rays, ok = camera.unproject_px(obs.uv_px[rows])
    rows, rays = rows[ok], rays[ok]
    a = obs_image[rows]
    rays_obj = np.einsum("nij,nj->ni", rot[a], rays)
    est, good = forward_intersection(rays_obj, centre[a], obs_point[rows], len(point_ids))
    fill = missing & good
    points[fill] = est[fill]
    lost = [point_ids[p] for p in np.flatnonzero(missing & ~good)]
    if lost:
        warnings.add(f"tie points without reference coordinates that could not be "
                     f"intersected, left out: {_names(lost)}")
    found = int(fill.sum())
    if found:
        log.info("%d tie points intersected", found)
    return points


def _enough_rays(keep, obs_image, obs_point, settings, names, point_ids, control, warnings):
    """Leave out points with one ray (bundle) and images with too few points, until stable;
    `control` (P,) marks the points with reference coordinates and role control."""
    need = min_points(settings)
    keep = keep.copy()
    # control points also work with one ray
    fixed_ok = control & (settings.mode == "bundle") & (settings.datum == "control")
    while True:
        rays = np.bincount(obs_point[keep], minlength=len(point_ids))
        single = (rays == 1) & ~fixed_ok & (settings.mode == "bundle")
        per_image = np.bincount(obs_image[keep], minlength=len(names))
        few = (per_image > 0) & (per_image < need)
        if not single.any() and not few.any():
            return keep
        if few.any():
            listed = _names(names[a] for a in np.flatnonzero(few))
            if settings.mode == "resection":
                raise InputError(f"image {listed}: {int(per_image[few][0])} points, fewer than "
                                 f"the {need} the unknowns need")
            warnings.add(f"images with fewer than {need} points left out: {listed}")
            keep &= ~few[obs_image]
        if single.any():
            warnings.add(f"points with a single ray left out: "
                         f"{_names(point_ids[p] for p in np.flatnonzero(single))}")
            keep &= ~single[obs_point]


def _check_solvable(layout, settings):
    if layout.n_images == 0 or (settings.mode == "bundle" and layout.n_images < 2):
        raise InputError("fewer than 2 images could be oriented; see the warnings")
    ref = layout.point_reference
    if settings.mode == "bundle" and settings.datum == "control":
        control = np.array([r == "control" for r in layout.roles]) & np.isfinite(ref).all(1)
        what, mask = "control points", control
    elif settings.mode == "bundle":
        what, mask = "points with reference coordinates (the free-network datum)", \
            layout.in_datum
    else:
        what, mask = "reference points", np.isfinite(ref).all(1)
    spread = np.linalg.svd(ref[mask] - ref[mask].mean(0), compute_uv=False) \
        if mask.sum() >= 3 else np.zeros(3)
    if mask.sum() < 3 or spread[1] <= 1e-6 * max(spread[0], 1e-300):
        raise InputError(f"the observed {what} are fewer than 3 or collinear; "
                         "add points or use another datum")
    redundancy = layout.n_equations() - layout.n_unknowns() + layout.datum_defect
    if redundancy < 1:
        raise InputError(f"{layout.n_equations()} observations for {layout.n_unknowns()} "
                         "unknowns: no redundancy; estimate fewer parameters or add points")
