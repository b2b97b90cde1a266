"""The analytic target texture of docs/conventions.md, Targets in a target's local frame.

Coordinates (u, v) are in units of the disc diameter d, origin at the disc centre, v up and
u = v x n (n into the room), so the marker reads unmirrored from inside. Reflectances are
linear. Anti-aliasing: pixels whose footprint touches an edge are averaged over sub-samples
placed through the local affine map pixel -> (u, v) (exact to second order within a pixel).
"""

import cv2
import numpy as np

from pipeline.errors import ConfigError

WHITE = 0.9
BLACK = 0.05


def aruco_dictionary(name):
    """The cv2.aruco predefined dictionary called `name` (e.g. DICT_4X4_250)."""
    code = getattr(cv2.aruco, name, None)
    if not name.startswith("DICT_") or not isinstance(code, int):
        raise ConfigError(f"targets.dictionary: {name!r} is not a cv2.aruco predefined "
                          "dictionary (e.g. DICT_4X4_250)")
    return cv2.aruco.getPredefinedDictionary(code)


class TargetTexture:
    """Disc on a square, optionally with an ArUco marker below it (docs/conventions.md, Targets)."""

    def __init__(self, targets_cfg, wall_reflectance):
        self.dictionary = aruco_dictionary(targets_cfg.dictionary)
        self.n_modules = self.dictionary.markerSize + 2  # one-module black border each side
        self.side = targets_cfg.marker_side
        self.offset = targets_cfg.marker_offset
        self.module = self.side / self.n_modules
        self.wall = wall_reflectance
        bright = targets_cfg.polarity == "bright"
        self.square_value = BLACK if bright else WHITE
        self.disc_value = WHITE if bright else BLACK
        self.n_markers = self.dictionary.bytesList.shape[0]

    def bits(self, marker_id):
        """(n, n) bool, True where the marker is white; row 0 is the top (+v) edge."""
        if not 0 <= marker_id < self.n_markers:
            raise ConfigError(f"marker id {marker_id} is outside the dictionary (0.."
                              f"{self.n_markers - 1}); use fewer coded targets")
        image = cv2.aruco.generateImageMarker(self.dictionary, int(marker_id), self.n_modules, 1)
        return image > 127

    def extent(self, coded):
        """(u_half, v_min, v_max) of the whole printed target, in d."""
        if not coded:
            return 1.0, -1.0, 1.0
        half = self.side / 2.0
        return max(1.0, half), min(-1.0, -self.offset - half), max(1.0, -self.offset + half)

    def reflectance(self, u, v, bits=None):
        """Linear reflectance at (u, v); the wall's value outside the target."""
        value = np.full(np.shape(u), self.wall, dtype=float)
        value[np.maximum(np.abs(u), np.abs(v)) <= 1.0] = self.square_value
        value[u * u + v * v <= 0.25] = self.disc_value
        if bits is not None:
            half = self.side / 2.0
            col = np.floor((u + half) / self.module)
            row = np.floor((half - (v + self.offset)) / self.module)
            inside = (col >= 0) & (col < self.n_modules) & (row >= 0) & (row < self.n_modules)
            white = bits[row[inside].astype(int), col[inside].astype(int)]
            value[inside] = np.where(white, WHITE, BLACK)
        return value

    def near_edge(self, u, v, radius, coded):
        """True where an edge lies within `radius` (d units) of (u, v); conservative."""
        with np.errstate(invalid="ignore"):
            edge = np.abs(np.hypot(u, v) - 0.5) < radius
            edge |= np.abs(np.maximum(np.abs(u), np.abs(v)) - 1.0) < radius
            if coded:
                half = self.side / 2.0
                w = v + self.offset
                in_box = (np.abs(u) < half + radius) & (np.abs(w) < half + radius)
                du = np.abs((u + half) / self.module - np.round((u + half) / self.module))
                dw = np.abs((w + half) / self.module - np.round((w + half) / self.module))
                edge |= in_box & (np.minimum(du, dw) * self.module < radius)
        return edge

    def render(self, uv, jac, bits, supersample):
        """Anti-aliased reflectance of pixels with centres uv (M, 2) and affine maps jac.

        jac (M, 2, 2) holds d(u, v)/d(column, row) in d per pixel.
        """
        u, v = uv[:, 0], uv[:, 1]
        value = self.reflectance(u, v, bits)
        radius = 0.5 * (np.linalg.norm(jac[:, :, 0], axis=1) + np.linalg.norm(jac[:, :, 1], axis=1))
        edge = np.flatnonzero(self.near_edge(u, v, 1.05 * radius, bits is not None))
        if edge.size and supersample > 1:
            steps = (np.arange(supersample) + 0.5) / supersample - 0.5
            dc, dr = [g.ravel() for g in np.meshgrid(steps, steps)]
            j = jac[edge]
            su = u[edge, None] + j[:, 0, 0, None] * dc + j[:, 0, 1, None] * dr
            sv = v[edge, None] + j[:, 1, 0, None] * dc + j[:, 1, 1, None] * dr
            value[edge] = self.reflectance(su, sv, bits).mean(axis=1)
        return value
