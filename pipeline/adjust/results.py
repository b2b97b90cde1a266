"""AdjustmentResult: the adjusted block, its precision, and its Results (pipeline.results).

Standard deviations are a posteriori: sigma_x = s0 sqrt(q_xx) with s0^2 = vTPv / r, the
weights being 1 / sigma^2 of each observation in px (image points) or m (control points).
sigma0_px = s0 * (RMS of the a priori sigmas of the image coordinates used): the measurement
precision in px the residuals show. Without su, sv that RMS is adjustment.sigma_px; with the
detector's per-target su, sv it is their RMS, so sigma0_px stays a precision in pixels.
"""

from dataclasses import dataclass, field

import numpy as np

from pipeline.adjust import flex, rigid
from pipeline.adjust.covariance_json import covariance_json
from pipeline.adjust.statistics import (
    check_point_differences,
    correlations,
    normalised_residuals,
    reduced_labels,
)
from pipeline.camera import (
    EXTERIOR_NAMES,
    PARAM_INDEX,
    PARAM_NAMES,
    angles_from_matrix,
    incidence_angle,
    rad_to_gon,
)
from pipeline.orient.geometry import rotation_from_vector
from pipeline.results import (
    Estimate,
    PointOffsets,
    PointTable,
    ResidualTable,
    Results,
    Sensor,
)


def _angle_jacobian(rotation, eps=1e-6):
    """d(omega, phi, kappa) / d(local rotation) (n, 3, 3) by central differences."""
    cols = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = eps
        plus = angles_from_matrix(rotation @ rotation_from_vector(e))
        minus = angles_from_matrix(rotation @ rotation_from_vector(-e))
        cols.append(np.angle(np.exp(1j * (plus - minus))) / (2 * eps))
    return np.stack(cols, axis=-1)


def _entry(value, std):
    std = float(std)
    return Estimate(float(value), std if np.isfinite(std) else 0.0)


@dataclass(frozen=True)
class AdjustmentResult:
    layout: object
    state: object
    cov: object
    lin: object
    settings: object
    camera_cfg: object
    reference: object
    iterations: int
    n_input: int
    outliers: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    converged: bool = True

    def __repr__(self):
        return (f"AdjustmentResult({self.settings.mode}, {self.camera_cfg.model}, "
                f"{self.layout.n_images} images, {self.layout.n_points} points, "
                f"sigma0 {self.sigma0_px:.4g} px, {self.iterations} iterations, "
                f"{len(self.outliers)} outliers)")

    @property
    def sigma0_px(self):
        return self.cov.s0 * float(np.sqrt(np.mean(self.layout.sigma_px**2)))

    @property
    def images(self):
        return self.layout.images

    def _image(self, image):
        try:
            return self.layout.images.index(image)
        except ValueError:
            raise KeyError(f"image {image!r} is not in the adjustment") from None

    def camera_params(self, image):
        """(10,) camera parameters of `image` in the units of docs/conventions.md."""
        return self.state.params[self._image(image)].copy()

    def exterior(self, image):
        """(6,) X0, Y0, Z0 [m], omega, phi, kappa [rad]."""
        a = self._image(image)
        return np.concatenate([self.state.centre[a], angles_from_matrix(self.state.rotation[a])])

    @property
    def point_ids(self):
        return self.layout.point_ids

    @property
    def points_m(self):
        return self.state.points.copy()

    @property
    def _input_order(self):
        return np.argsort(self.layout.obs_source, kind="stable")

    @property
    def used(self):
        """(n_input,) mask of the caller's observations that the final adjustment used."""
        mask = np.zeros(self.n_input, bool)
        mask[self.layout.obs_source] = True
        return mask

    @property
    def used_rows(self):
        """(n_used,) rows of the caller's observations that were used, in input order; the
        residuals below are aligned with them."""
        return self.layout.obs_source[self._input_order]

    @property
    def residuals_px(self):
        """(n_used, 2) observed - computed u, v of the used observations, in input order."""
        return self.lin.residual_px[self._input_order]

    @property
    def normalized_residuals(self):
        """(n_used,) data-snooping statistic w of each used observation (max over u, v)."""
        return normalised_residuals(self.lin, self.cov).max(1)[self._input_order]

    @property
    def removed(self):
        return [(o["image"], o["id"]) for o in self.outliers]

    def _std(self):
        return self.cov.s0 * np.sqrt(np.clip(np.diag(self.cov.m), 0.0, None))

    def _interior(self):
        layout, std = self.layout, self._std()
        offset = 6 * layout.n_images
        common, per_image = {}, {}
        for name in PARAM_NAMES:
            k = PARAM_INDEX[name]
            cols = [offset + j for j, (n, _) in enumerate(layout.cam_labels) if n == name]
            if not cols:
                common[name] = _entry(self.state.params[0, k], 0.0)
            elif len(cols) == 1 and layout.cam_labels[cols[0] - offset][1] is None:
                common[name] = _entry(self.state.params[0, k], std[cols[0]])
            else:  # per image: the mean over the images, with its propagated precision
                sub = self.cov.m[np.ix_(cols, cols)]
                mean_std = self.cov.s0 * np.sqrt(max(sub.sum(), 0.0)) / len(cols)
                common[name] = _entry(self.state.params[:, k].mean(), mean_std)
                for c in cols:
                    image = layout.cam_labels[c - offset][1]
                    a = layout.images.index(image)
                    per_image.setdefault(image, {})[name] = _entry(self.state.params[a, k],
                                                                   std[c])
        return common, per_image

    def _exteriors(self):
        layout, std = self.layout, self._std()
        jac = _angle_jacobian(self.state.rotation)
        out = {}
        for a, image in enumerate(layout.images):
            block = self.cov.m[6 * a + 3:6 * a + 6, 6 * a + 3:6 * a + 6]
            angle_std = self.cov.s0 * np.sqrt(np.clip(np.diag(jac[a] @ block @ jac[a].T), 0, None))
            ext = self.exterior(image)
            angles = rad_to_gon(ext[3:])
            # omega in (-199, 201] gon: a camera looking up reads 200 (docs/conventions.md, paper
            # Table 2, the synthetic truth), not -199.9996 for a slight tilt past the seam.
            angles[0] = angles[0] + 400.0 if angles[0] <= -199.0 else angles[0]
            values = list(ext[:3]) + list(angles)
            stds = list(std[6 * a:6 * a + 3]) + list(rad_to_gon(angle_std))
            out[image] = {n: _entry(v, s) for n, v, s in zip(EXTERIOR_NAMES, values, stds)}
        return out

    def _point_std(self):
        std = self.cov.s0 * np.sqrt(np.clip(np.einsum("pii->pi", self.cov.qpp), 0.0, None))
        if self.layout.board_names:  # points of rigid boards: from their board's pose
            std = std + rigid.point_std(self.layout, self.state, self.cov)
        if self.layout.flex is not None:  # flexed boards: from their pose and flex
            std = flex.point_std(self.layout, self.state, self.cov, std)
        return std

    def _check_points(self):
        layout = self.layout
        ref = layout.point_reference
        has_ref = np.isfinite(ref).all(1)
        check = has_ref & np.array([r == "check" for r in layout.roles])
        if layout.mode == "resection":
            return None
        free = layout.datum == "free"
        if free:
            fit = has_ref & ~check
            if not check.any() or fit.sum() < 3:
                check, fit = has_ref, has_ref
        elif not check.any():
            return None
        diff = check_point_differences(self.state.points, np.where(has_ref[:, None], ref, 0.0),
                                       fit if free else None, check, free)
        if diff is None:
            return None
        diff_mm = diff * 1000.0
        rms = np.sqrt((diff_mm**2).mean(0))
        ids = list(map(layout.point_ids.__getitem__, np.flatnonzero(check).tolist()))
        return {"n": len(ids), "rms_mm": dict(zip("XYZ", map(float, rms))),
                "transform": "similarity" if free else "none",
                "fitted_on": int(fit.sum()) if free else 0,
                "points": PointOffsets(ids, diff_mm)}

    def _max_incidence_deg(self):
        """The widest ray of any used observation: the calibrated field (for exports)."""
        layout, state = self.layout, self.state
        d = state.points[layout.obs_point] - state.centre[layout.obs_image]
        p_cam = np.einsum("nji,nj->ni", state.rotation[layout.obs_image], d)
        return float(np.degrees(incidence_angle(p_cam)).max()) if len(p_cam) else 0.0

    def _residual_table(self):
        layout, order = self.layout, self._input_order
        return ResidualTable(layout.images, layout.obs_image[order],
                             layout.point_ids, layout.obs_point[order],
                             layout.uv_px[order], self.lin.residual_px[order])

    def results(self):
        """The typed Results (pipeline.results) whose to_json() is results.json."""
        layout, settings, cam = self.layout, self.settings, self.camera_cfg
        point_std = self._point_std()
        estimated = layout.point_free
        prec = np.sqrt((point_std[estimated] ** 2).mean(0)) * 1000 if estimated.any() \
            else np.zeros(3)
        norm = np.hypot(*self.lin.residual_px.T)
        offset = 6 * layout.n_images
        # not the board poses and flex (the last shared columns, labelled "board ...")
        n_cam = offset + sum(not n.startswith("board ") for n, _ in layout.cam_labels)
        common, per_image = self._interior()
        return Results(
            model=cam.model, mode=settings.mode, interior_mode=settings.interior,
            converged=bool(self.converged), iterations=int(self.iterations),
            sigma0_px=float(self.sigma0_px), n_observations=int(layout.n_equations()),
            n_unknowns=int(layout.n_unknowns()), redundancy=int(self.cov.redundancy),
            interior_common=common, interior_per_image=per_image, images=self._exteriors(),
            points=PointTable(layout.point_ids, self.state.points,
                              np.where(np.isfinite(point_std), point_std, 0.0), layout.roles),
            object_precision_rms_mm=dict(zip("XYZ", map(float, prec))),
            correlations=tuple(correlations(self.cov.m[:n_cam, :n_cam],
                                            reduced_labels(layout)[offset:n_cam], offset)
                               if layout.n_cam else ()),
            outliers=tuple(self.outliers),
            camera=Sensor(cam.model, cam.width_px, cam.height_px, cam.pixel_size_mm),
            parameters_estimated=tuple(layout.estimated),
            datum="control" if settings.mode == "resection" else settings.datum,
            residuals={"rms_px": float(np.sqrt((norm**2).mean())), "max_px": float(norm.max())},
            n_image_points=int(len(layout.obs_image)),
            max_incidence_deg=self._max_incidence_deg(),
            sigma_px_apriori=float(settings.sigma_px),
            variance_factor=float(self.cov.variance_factor), warnings=tuple(self.warnings),
            check_points=self._check_points(),
            covariance=covariance_json(layout, self.state.rotation, self.cov.m,
                                       self.cov.variance_factor),
            residual_table=self._residual_table())

    def to_json(self):
        """The results.json dict (docs/conventions.md)."""
        return self.results().to_json()
