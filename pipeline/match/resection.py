"""Resection with a few interior parameters free, to predict where reference points image.

The nominal camera of a config ignores the lens's distortion (tens of px near the image circle
for the paper's Nikkor), so predictions from a plain resection are too coarse to tell close
targets apart. Freeing c, x0, y0 and A1-A3 alongside the exterior orientation brings the
predictions to the measurement level once enough points are identified. This is only a tool
of identification; the calibration itself is the adjustment stage's work.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.camera import PARAM_INDEX, Camera, angles_from_matrix, rotation_matrix
from pipeline.orient.damped import damped_step
from pipeline.orient.geometry import linearise, rotation_from_vector

FREE_MANY = ("c", "x0", "y0", "A1", "A2", "A3")
FREE_FEW = ("c",)


@dataclass(frozen=True)
class Predictor:
    """Camera (with fitted interior) and exterior that predict pixel positions."""

    camera: Camera
    exterior: np.ndarray
    rms_px: float = float("inf")

    def project(self, xyz):
        """Pixel positions (N, 2) and a mask of points imaged on the sensor."""
        r = rotation_matrix(self.exterior[3:])
        cam = self.camera
        uv, valid, *_ = linearise(cam.model, (cam.width_px, cam.height_px, cam.pixel_size_mm),
                                  np.asarray(xyz, float), r, self.exterior[:3], cam.params)
        return uv, valid & cam.on_sensor(uv)


def refine(predictor, uv_px, xyz, free=None, iterations=15, huber_px=None):
    """Levenberg-Marquardt on pixel residuals with exterior + `free` parameters, Huber
    weighted (at `huber_px`, default 3 x a robust residual scale). Returns a Predictor."""
    uv = np.asarray(uv_px, float)
    xyz = np.asarray(xyz, float)
    if free is None:
        free = FREE_MANY if len(uv) >= 30 else FREE_FEW
    cols = [PARAM_INDEX[n] for n in free]
    cam = predictor.camera
    sensor = (cam.width_px, cam.height_px, cam.pixel_size_mm)
    rot = rotation_matrix(predictor.exterior[3:])
    centre = predictor.exterior[:3].copy()
    params = cam.params.copy()
    def evaluate(r, c, p):
        uv_hat, valid, d_par, d_ext, _ = linearise(cam.model, sensor, xyz, r, c, p)
        jac = np.concatenate([d_ext, d_par[..., cols]], axis=-1)
        return uv - uv_hat, valid, jac

    res, valid, jac = evaluate(rot, centre, params)
    # Scale the columns to unit norm so the damping treats them alike (A3 is ~1e-9 mm^-6).
    norms = np.sqrt(np.einsum("nki,nki->i", jac[valid], jac[valid]))
    scale = 1.0 / np.maximum(norms, 1e-30)
    lam = 1e-3
    for _ in range(iterations):
        err = np.hypot(*res.T)
        h = huber_px or 3.0 * 1.4826 * np.median(err[valid]) + 1e-3
        w = valid * np.minimum(1.0, h / np.maximum(err, 1e-12))
        j = jac * scale
        jw = j * w[:, None, None]
        normal = np.einsum("nki,nkj->ij", jw, j)
        grad = np.einsum("nki,nk->i", jw, res)
        cost = float((w[:, None] * res**2).sum())

        def trial(raw, w=w, rot=rot, centre=centre, params=params):
            step = raw * scale
            r_new, c_new = rot @ rotation_from_vector(step[3:6]), centre + step[:3]
            p_new = params.copy()
            p_new[cols] += step[6:]
            res_new, valid_new, jac_new = evaluate(r_new, c_new, p_new)
            cost_new = float((w[:, None] * np.where(valid_new[:, None], res_new, 1e3) ** 2).sum())
            return cost_new, (step, r_new, c_new, p_new, res_new, valid_new, jac_new)

        _, cost_new, kept, lam = damped_step(normal, grad, np.eye(len(normal)), lam, cost, trial)
        if cost_new > cost:
            break
        step, rot, centre, params, res, valid, jac = kept
        lam = max(lam / 10.0, 1e-9)
        if np.abs(step[:6]).max() < 1e-9:
            break
    err = np.hypot(*res.T)
    rms = float(np.sqrt(np.median(err[valid] ** 2))) if valid.any() else float("inf")
    exterior = np.concatenate([centre, angles_from_matrix(rot)])
    fitted = Camera(cam.model, cam.width_px, cam.height_px, cam.pixel_size_mm, params)
    return Predictor(fitted, exterior, rms)
