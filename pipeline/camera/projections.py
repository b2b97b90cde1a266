"""The five ideal projections r(alpha) (docs/conventions.md), one small class each, in one registry.

Each projection is written as r = c * h(t) * sin(alpha) with t = cos(alpha), so the reduced
image point is xb = c * h(t) * x / |P|: smooth on the optical axis (no division by rho) and
valid past 90 degrees wherever the model is (alpha from atan2, never atan(rho / z)).
"""

import numpy as np

PROJECTIONS = {}


def register(cls):
    PROJECTIONS[cls.name] = cls()
    return cls


def get_projection(name):
    """The registered projection called `name`; an unknown name lists the valid ones."""
    try:
        return PROJECTIONS[name]
    except KeyError:
        valid = ", ".join(sorted(PROJECTIONS))
        raise KeyError(f"unknown camera model {name!r}; valid models: {valid}") from None


class Projection:
    name = ""
    max_incidence_rad = np.pi
    max_inclusive = False

    def radius(self, alpha_rad, c_mm):
        """Ideal image radius r(alpha) in mm."""
        raise NotImplementedError

    def incidence(self, radius_mm, c_mm):
        """alpha(r) in radians and a mask of radii the model can reach."""
        raise NotImplementedError

    def h(self, t):
        """r / (c sin(alpha)) as a function of t = cos(alpha)."""
        raise NotImplementedError

    def dh_dt(self, t):
        raise NotImplementedError

    def valid_incidence(self, alpha_rad):
        a = np.asarray(alpha_rad)
        if self.max_inclusive:
            return a <= self.max_incidence_rad + 1e-12
        return a < self.max_incidence_rad


@register
class Perspective(Projection):
    name = "perspective"
    max_incidence_rad = np.pi / 2

    def radius(self, alpha_rad, c_mm):
        return c_mm * np.tan(alpha_rad)

    def incidence(self, radius_mm, c_mm):
        return np.arctan(radius_mm / c_mm), np.ones(np.shape(radius_mm), bool)

    def h(self, t):
        return 1.0 / t

    def dh_dt(self, t):
        return -1.0 / t**2


@register
class Equidistant(Projection):
    name = "equidistant"

    def radius(self, alpha_rad, c_mm):
        return c_mm * alpha_rad

    def incidence(self, radius_mm, c_mm):
        alpha = radius_mm / c_mm
        return alpha, alpha < np.pi

    def h(self, t):
        alpha = np.arccos(np.clip(t, -1.0, 1.0))
        return 1.0 / np.sinc(alpha / np.pi)  # alpha / sin(alpha), 1 on the axis

    def dh_dt(self, t):
        alpha = np.arccos(np.clip(t, -1.0, 1.0))
        s = np.sin(alpha)
        small = alpha < 1e-3
        safe = np.where(small, 1.0, s)
        exact = -(safe - alpha * np.cos(alpha)) / safe**3
        # Series of -(sin a - a cos a) / sin^3 a about 0, where the ratio cancels badly.
        return np.where(small, -(1.0 / 3.0 + 2.0 * alpha**2 / 15.0), exact)


@register
class Equisolid(Projection):
    name = "equisolid"

    def radius(self, alpha_rad, c_mm):
        return 2.0 * c_mm * np.sin(alpha_rad / 2.0)

    def incidence(self, radius_mm, c_mm):
        q = radius_mm / (2.0 * c_mm)
        ok = np.abs(q) < 1.0
        return 2.0 * np.arcsin(np.clip(q, -1.0, 1.0)), ok

    def h(self, t):
        return np.sqrt(2.0 / (1.0 + t))  # 1 / cos(alpha / 2)

    def dh_dt(self, t):
        return -0.5 * np.sqrt(2.0) * (1.0 + t) ** -1.5


@register
class Orthographic(Projection):
    name = "orthographic"
    max_incidence_rad = np.pi / 2
    max_inclusive = True

    def radius(self, alpha_rad, c_mm):
        return c_mm * np.sin(alpha_rad)

    def incidence(self, radius_mm, c_mm):
        q = radius_mm / c_mm
        ok = np.abs(q) <= 1.0
        return np.arcsin(np.clip(q, -1.0, 1.0)), ok

    def h(self, t):
        return np.ones_like(t)

    def dh_dt(self, t):
        return np.zeros_like(t)


@register
class Stereographic(Projection):
    name = "stereographic"

    def radius(self, alpha_rad, c_mm):
        return 2.0 * c_mm * np.tan(alpha_rad / 2.0)

    def incidence(self, radius_mm, c_mm):
        return 2.0 * np.arctan(radius_mm / (2.0 * c_mm)), np.ones(np.shape(radius_mm), bool)

    def h(self, t):
        return 2.0 / (1.0 + t)  # 1 / cos^2(alpha / 2)

    def dh_dt(self, t):
        return -2.0 / (1.0 + t) ** 2
