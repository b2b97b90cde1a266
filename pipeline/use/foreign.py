"""Cameras of other software read back for `fisheye diff` (docs/uncertainty.md): each offers
width_px, height_px, project_px and unproject_px in our camera frame (looking along -z, y up;
docs/conventions.md), so pipeline.quality.diff compares them with ours.

OpenCV frames look along +z with y down: (x, y, z)_opencv = (x, -y, -z).
"""

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from pipeline.errors import InputError
from pipeline.use.export import project_opencv, to_opencv_frame


def _on_sensor(camera, uv):
    return ((uv[..., 0] >= -0.5) & (uv[..., 0] <= camera.width_px - 0.5)
            & (uv[..., 1] >= -0.5) & (uv[..., 1] <= camera.height_px - 0.5))


def newton_unproject(project_px, uv, start_rays, iterations=30, tol_px=1e-9):
    """Rays (our frame) that project_px maps onto uv, by Gauss-Newton on two angles about the
    start rays (numerical 2 x 2 Jacobian); the mask says where it converged."""
    uv = np.asarray(uv, float)
    rays = start_rays / np.linalg.norm(start_rays, axis=-1, keepdims=True)
    # Tangent basis at each start ray; a ray is start + a e1 + b e2, renormalised.
    helper = np.where(np.abs(rays[..., :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(rays, helper)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(rays, e1)
    ab = np.zeros(uv.shape[:-1] + (2,))
    h = 1e-7

    def ray(ab):
        r = rays + ab[..., :1] * e1 + ab[..., 1:] * e2
        return r / np.linalg.norm(r, axis=-1, keepdims=True)

    err = np.full(uv.shape[:-1], np.inf)
    for _ in range(iterations):
        q, _ = project_px(ray(ab))
        r = q - uv
        err = np.linalg.norm(r, axis=-1)
        if np.all(~np.isfinite(err) | (err < tol_px)):
            break
        ja = (project_px(ray(ab + [h, 0.0]))[0] - q) / h
        jb = (project_px(ray(ab + [0.0, h]))[0] - q) / h
        jac = np.stack([ja, jb], axis=-1)
        det = np.linalg.det(jac)
        good = np.isfinite(det) & (np.abs(det) > 1e-300)
        step = np.linalg.solve(np.where(good[..., None, None], jac, np.eye(2)),
                               np.where(good[..., None], r, 0.0)[..., None])[..., 0]
        ab = ab - np.clip(step, -0.2, 0.2)
    return ray(ab), np.isfinite(err) & (err < 1e-6)


@dataclass(frozen=True)
class OpenCVCamera:
    """cv2.fisheye (Kannala-Brandt, 4 coefficients) or the rational model (8), as exported."""

    model: str
    width_px: int
    height_px: int
    K: np.ndarray
    D: np.ndarray
    max_incidence_deg: float | None = None

    def project_px(self, points_cam):
        p = to_opencv_frame(points_cam)
        front = p[..., 2] > 1e-12
        safe = np.where(front[..., None], p, [0.0, 0.0, 1.0])
        uv = project_opencv(self.model, safe, self.K, self.D)
        return uv, front & np.isfinite(uv).all(-1) & _on_sensor(self, uv)

    def unproject_px(self, uv_px):
        uv = np.asarray(uv_px, float)
        start = np.stack([(uv[..., 0] - self.K[0, 2]) / self.K[0, 0],
                          (uv[..., 1] - self.K[1, 2]) / self.K[1, 1],
                          np.ones(uv.shape[:-1])], axis=-1)
        rays, ok = newton_unproject(self.project_px, uv, to_opencv_frame(start))
        return rays, ok & (to_opencv_frame(rays)[..., 2] > 0)


def _node(storage, key, where, matrix=False):
    node = storage.getNode(key)
    if node.empty():
        raise InputError(f"{where}: missing key {key!r} of an OpenCV export")
    return node.mat() if matrix else node.real()


def read_opencv_yaml(path):
    """An OpenCVCamera from the cv2.FileStorage YAML of `fisheye export --to opencv[-fisheye]`."""
    where = str(path)
    storage = cv2.FileStorage(where, cv2.FILE_STORAGE_READ)
    try:
        if not storage.isOpened():
            raise InputError(f"{where}: cannot read as an OpenCV YAML file")
        model_node = storage.getNode("model")
        d = np.asarray(_node(storage, "D", where, matrix=True), float).ravel()
        model = model_node.string() if not model_node.empty() else \
            ("opencv-fisheye" if len(d) == 4 else "opencv-rational")
        if model not in ("opencv-fisheye", "opencv-rational") or \
                len(d) != {"opencv-fisheye": 4, "opencv-rational": 8}[model]:
            raise InputError(f"{where}: model {model!r} with {len(d)} coefficients D is not "
                             "an OpenCV fisheye (4) or rational (8) camera")
        k = np.asarray(_node(storage, "K", where, matrix=True), float)
        field = storage.getNode("max_incidence_deg")
        return OpenCVCamera(model, int(_node(storage, "image_width", where)),
                            int(_node(storage, "image_height", where)), k, d,
                            None if field.empty() else field.real())
    finally:
        storage.release()


def read_foreign_yaml(path):
    """An OpenCV export (cv2.FileStorage, `%YAML:1.0`) or a Kalibr camchain (ds, eucm)."""
    head = Path(path).read_text(encoding="utf-8", errors="replace")[:64]
    if head.lstrip().startswith("%YAML"):
        return read_opencv_yaml(path)
    from pipeline.use.kalibr import read_camchain

    return read_camchain(path)


COLMAP_MODELS = {"OPENCV_FISHEYE": ("opencv-fisheye", 4), "FULL_OPENCV": ("opencv-rational", 8)}


def read_colmap(path, camera_id=1):
    """An OpenCVCamera from a COLMAP cameras.txt line (as `fisheye export --to colmap` writes):
    principal point moved back by -0.5 px from COLMAP's pixel origin to ours."""
    where = str(path)
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        fields = line.split()
        if not fields or fields[0].startswith("#") or fields[0] != str(camera_id):
            continue
        if len(fields) < 4 or fields[1] not in COLMAP_MODELS:
            raise InputError(f"{where}: camera {camera_id} model "
                             f"{fields[1] if len(fields) > 1 else '?'} is not supported; valid: "
                             f"{', '.join(COLMAP_MODELS)}")
        model, n = COLMAP_MODELS[fields[1]]
        try:
            width, height = int(fields[2]), int(fields[3])
            values = [float(v) for v in fields[4:]]
        except ValueError:
            raise InputError(f"{where}: camera {camera_id}: non-numeric values") from None
        if len(values) != 4 + n:
            raise InputError(f"{where}: camera {camera_id}: {fields[1]} needs {4 + n} parameters")
        fx, fy, cx, cy = values[:4]
        k = np.array([[fx, 0.0, cx - 0.5], [0.0, fy, cy - 0.5], [0.0, 0.0, 1.0]])
        return OpenCVCamera(model, width, height, k, np.array(values[4:]))
    raise InputError(f"{where}: no camera {camera_id}; expected a COLMAP cameras.txt")
