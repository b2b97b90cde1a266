"""Unit normals of flat targets from the point field and the cameras that see them.

A target's normal is that of the local plane through it and its neighbours: of the planes
through the target and two of its `PAIRED` nearest points, the one that most of its `VOTERS`
nearest points lie on (within `tol_m`) and that has every observing camera in front of it (a
flat target is seen from its front only), refitted to all its inliers. Candidates come from
close by, votes from further: on a face of a room the face's plane collects the points of the
face, while a plane that happens to pass near a few points of two faces collects no more.
Accepted when at least four points lie on it and they spread in two directions (not a line).
Elsewhere (an isolated target, a curved field) `normal` points from the target to the mean of
its observing cameras' centres and `from_plane` is False: only an orientation, often tens of
degrees off the target's plane (in the synthetic room a correction with it removes 1 % of the
eccentricity: bench/results.md), so the correction leaves those targets as measured.
Vectorised over points and candidate planes.
"""

from dataclasses import dataclass
from itertools import combinations

import numpy as np

PAIRED = 10
VOTERS = 24
MIN_INLIERS = 4
CHUNK = 2048  # targets per vectorised step


@dataclass(frozen=True)
class TargetNormals:
    normal: np.ndarray    # (P, 3) unit, towards the observing cameras
    from_plane: np.ndarray  # (P,) True: local plane of the field; False: facing the cameras

    def counts(self):
        return {"plane": int(self.from_plane.sum()), "none": int((~self.from_plane).sum())}


def facing_cameras(points_m, obs_point, obs_centre_m):
    """(P, 3) unit vectors from each point to the mean centre of the cameras observing it."""
    points = np.asarray(points_m, float)
    seen = np.zeros_like(points)
    np.add.at(seen, obs_point, obs_centre_m)
    count = np.bincount(obs_point, minlength=len(points))[:, None]
    towards = seen / np.maximum(count, 1) - points
    return towards / np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-12)


def target_normals(points_m, obs_point, obs_centre_m, tol_m, paired=PAIRED, voters=VOTERS,
                   only=None):
    """TargetNormals of points (P, 3) observed from camera centres obs_centre_m (n_obs, 3),
    obs_point (n_obs,) indexing the points; see the module docstring. `only` (indices)
    fits the planes of those points alone (the others face the cameras, from_plane False)."""
    points = np.asarray(points_m, float)
    obs_point = np.asarray(obs_point, int)
    n = len(points)
    k = min(voters, n - 1)
    k_pair = min(paired, k)
    towards = facing_cameras(points, obs_point, obs_centre_m)
    if k < MIN_INLIERS:
        return TargetNormals(towards, np.zeros(n, bool))

    from scipy.spatial import cKDTree  # here: its import costs 0.1 s of every `adjust`

    targets = np.arange(n) if only is None else np.unique(np.asarray(only, int))
    near = cKDTree(points).query(points[targets], k + 1)[1][:, 1:]
    pairs = np.array(list(combinations(range(k_pair), 2)))       # (M, 2)
    camera_rel = obs_centre_m - points[obs_point]                # (n_obs, 3)
    normal, good = towards.copy(), np.zeros(n, bool)
    position = np.full(n, -1)
    position[targets] = np.arange(len(targets))
    obs_position = position[obs_point]
    for s in range(0, len(targets), CHUNK):  # bounded memory: CHUNK x M x k at a time
        e = min(s + CHUNK, len(targets))
        t = targets[s:e]
        seen = (obs_position >= s) & (obs_position < e)
        normal[t], good[t] = _local_planes(points[near[s:e]] - points[t, None], towards[t],
                                           pairs, obs_position[seen] - s, camera_rel[seen],
                                           tol_m)
    return TargetNormals(normal, good)


def _local_planes(rel, towards, pairs, obs_point, camera_rel, tol_m):
    """(normals (p, 3), accepted (p,)) of p targets from their neighbours' offsets rel
    (p, k, 3), the pairs (M, 2) of neighbours that span candidate planes, and the cameras
    observing them (obs_point into the p targets, camera_rel = centre - target)."""
    n, m = len(rel), len(pairs)
    x, y, z = rel[..., 0], rel[..., 1], rel[..., 2]
    i, j = pairs[:, 0], pairs[:, 1]
    # Products as batched matmuls and components, not einsum over a trailing 3 (3x faster).
    cross = np.stack([y[:, i] * z[:, j] - z[:, i] * y[:, j],
                      z[:, i] * x[:, j] - x[:, i] * z[:, j],
                      x[:, i] * y[:, j] - y[:, i] * x[:, j]], axis=-1)   # (p, M, 3)
    size = np.sqrt(np.einsum("pmk,pmk->pm", cross, cross))
    length = np.sqrt(x * x + y * y + z * z)
    proper = size > 0.2 * length[:, i] * length[:, j]  # the two not in line with the target
    sign = np.where((cross @ towards[:, :, None])[..., 0] < 0, -1.0, 1.0)
    normals = cross * (sign / np.maximum(size, 1e-300))[..., None]
    inlier = np.abs(normals @ rel.transpose(0, 2, 1)) < tol_m                # (p, M, k)
    # A flat target is seen from its front only: every observing camera in front of the plane.
    front = (normals[obs_point] @ camera_rel[:, :, None])[..., 0] > 0        # (n_obs, M)
    behind = np.bincount((obs_point[:, None] * m + np.arange(m))[~front], minlength=n * m)
    in_front = behind.reshape(n, m) == 0
    score = np.where(proper & in_front, np.count_nonzero(inlier, axis=-1), -1)
    best = np.argmax(score, axis=1)
    chosen = inlier[np.arange(n), best]                          # (p, k)

    # Refit: the plane through the target (it lies on it) and its inliers, least squares.
    w = chosen[..., None].astype(float)
    scatter = np.einsum("pjk,pjl->pkl", rel * w, rel)
    eigval, eigvec = np.linalg.eigh(scatter)
    refit = eigvec[..., 0]
    refit *= np.where(np.einsum("pk,pk->p", refit, towards) < 0, -1.0, 1.0)[:, None]
    spread = eigval[:, 1] > (2.0 * tol_m) ** 2  # inliers span two directions, not one line
    good = (score[np.arange(n), best] >= MIN_INLIERS) & spread
    return np.where(good[:, None], refit, towards), good
