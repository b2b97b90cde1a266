"""Camera stations: the central upward one (spatial resection) and 9 convergent ones.

The convergent block follows the idea of the paper's Fig. 8: positions around the room centre
at alternating heights, each tilted towards the centre and rolled by multiples of 100 gon
about its axis, so most targets are seen from several images with good intersection angles.
"""

from dataclasses import dataclass

import numpy as np

from pipeline.camera import angles_from_matrix, gon_to_rad, rad_to_gon, rotation_matrix

UPWARD = np.diag([1.0, -1.0, -1.0])  # omega = 200 gon: camera -z along world +Z


@dataclass(frozen=True)
class Station:
    """One image: name, projection centre (m) and omega, phi, kappa (gon), as written out."""

    name: str
    position_m: np.ndarray
    angles_gon: np.ndarray

    @property
    def exterior(self):
        """(X0, Y0, Z0, omega, phi, kappa) in m and radians, from the stored gon values."""
        return np.concatenate([self.position_m, gon_to_rad(self.angles_gon)])

    @property
    def rotation(self):
        return rotation_matrix(gon_to_rad(self.angles_gon))


def _axis_angle(axis, angle_rad):
    """Rodrigues rotation matrix about a unit axis."""
    k = np.asarray(axis, float)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle_rad) * cross + (1 - np.cos(angle_rad)) * cross @ cross


def pointing(tilt_rad, tilt_azimuth_rad, roll_gon):
    """Rotation of a camera tilted from straight up towards an azimuth, rolled about its axis."""
    axis = np.array([-np.sin(tilt_azimuth_rad), np.cos(tilt_azimuth_rad), 0.0])
    roll = rotation_matrix(np.array([0.0, 0.0, float(gon_to_rad(roll_gon))]))
    return _axis_angle(axis, tilt_rad) @ UPWARD @ roll


def _station(index, position, rotation):
    # Round-trip through gon so the rendered pose is exactly the one written to camera.json.
    angles = np.asarray(rad_to_gon(angles_from_matrix(rotation)), float)
    # Up is omega = 200 (not -200) gon, as in docs/conventions.md; + 0.0 turns -0.0 into 0.0.
    angles = np.where(angles <= -200.0 + 1e-9, angles + 400.0, angles) + 0.0
    return Station(f"img_{index:02d}", np.asarray(position, float), angles)


def make_stations(cfg):
    """Stations of a SynthConfig: img_00 upward at the centre, then img_01..img_09."""
    room, st = cfg.room, cfg.stations
    centre = np.array([(room.x_min_m + room.x_max_m) / 2, (room.y_min_m + room.y_max_m) / 2])
    half = np.array([(room.x_max_m - room.x_min_m) / 2, (room.y_max_m - room.y_min_m) / 2])
    stations = [_station(0, [*centre, st.height_m], UPWARD)]
    if not st.convergent:
        return tuple(stations)
    tilt = np.radians(st.tilt_deg)
    for k in range(8):
        theta = np.radians(22.5 + 45.0 * k)
        xy = centre + st.offset * half * np.array([np.cos(theta), np.sin(theta)])
        z = st.height_m + (st.height_step_m if k % 2 else -st.height_step_m)
        rotation = pointing(tilt, theta + np.pi, 100.0 * (k % 4))
        stations.append(_station(k + 1, [*xy, z], rotation))
    # The ninth: near the centre, lower, half the tilt, rolled: a vertical base to img_00.
    stations.append(_station(9, [*centre, st.height_m - 2 * st.height_step_m],
                             pointing(tilt / 2, 0.0, 300.0)))
    return tuple(stations)
