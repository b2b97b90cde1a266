"""Datum of the free network: inner constraints on the object points' start values.

The collinearity equations do not change under a similarity transform of the whole block
(3 translations, 3 rotations, scale), so the normal matrix of a free network has a 7-dimensional
null space H. We solve with any generalised inverse and then fix the datum:

- the estimate is transformed after every step so that the datum points keep the centroid,
  the RMS distance from the centroid and the orientation (least squares) of their start
  values: the non-linear form of the inner constraints G^T dx = 0;
- the covariance is S-transformed to the inner-constraint datum (Baarda):
  Q = P Q_g P^T with P = I - H (G^T H)^-1 G^T, G = H on the datum points, 0 elsewhere.

Control-point datum needs nothing here: fixed points are no unknowns, weighted ones add their
pseudo-observations in normal.py.
"""

import numpy as np

from pipeline.orient.geometry import similarity_transform, skew


def _point_rows(points, centroid):
    """(P, 3, 7) derivative of points under [translation, rotation, scale]."""
    x = points - centroid
    eye = np.broadcast_to(np.eye(3), x.shape[:-1] + (3, 3))
    return np.concatenate([eye, -skew(x), x[..., None]], axis=-1)


def null_space(layout, state):
    """H_r (n_r, 7) on the reduced unknowns and H_p (P, 3, 7) on the points."""
    centroid = state.points[layout.in_datum].mean(0)
    h_p = _point_rows(state.points, centroid)
    n = layout.n_images
    h_ext = np.zeros((n, 6, 7))
    h_ext[:, :3] = _point_rows(state.centre, centroid)
    # R -> (I + [w]x) R = R (I + [R^T w]x): the local rotation moves by R^T w.
    h_ext[:, 3:, 3:6] = np.swapaxes(state.rotation, 1, 2)
    h_r = np.zeros((layout.n_reduced, 7))
    h_r[:6 * n] = h_ext.reshape(6 * n, 7)
    return h_r, h_p


def to_start_values(layout, state):
    """The state moved by the similarity transform that puts its datum points onto their start
    values in centroid, RMS scale and rotation."""
    mask = layout.in_datum
    fit = similarity_transform(state.points[mask], layout.point_reference[mask], scale="rms")
    return state if fit is None else state.transformed(*fit)


def constraint_rhs(layout, h_p):
    """G for the datum points as point right-hand sides (P, 3, 7), zero elsewhere."""
    return np.where(layout.in_datum[:, None, None], h_p, 0.0)


def s_transform(m, qpp, h_r, h_p, y_r, y_p, g_p):
    """Covariance blocks in the inner-constraint datum.

    m (n_r, n_r) and qpp (P, 3, 3) are blocks of a generalised inverse Q of the normal
    matrix, y = Q G (y_r (n_r, 7), y_p (P, 3, 7)). Returns the same blocks of P Q P^T.
    """
    flat_g, flat_h, flat_y = (x.reshape(-1, 7) for x in (g_p, h_p, y_p))
    e = np.linalg.inv(flat_g.T @ flat_h)
    # T = (G^T H)^-1 G^T Q = E Y^T (Q is symmetric); C = E (Y^T G) E^T.
    t_r = e @ y_r.T
    t_p = e @ np.swapaxes(y_p, 1, 2)  # (P, 7, 3)
    c = e @ (flat_y.T @ flat_g) @ e.T
    # In place: m of 1,000 images is 0.3 GB. m - H T - T^T H^T + H C H^T = m - H (T - C H^T /
    # 2) - (T - C H^T / 2)^T H^T, C symmetric.
    u = t_r - 0.25 * (c + c.T) @ h_r.T
    m_inner = m - h_r @ u
    m_inner -= u.T @ h_r.T
    ht = h_p @ t_p
    q_inner = qpp - ht - np.swapaxes(ht, 1, 2) + (h_p @ c) @ np.swapaxes(h_p, 1, 2)
    m_inner += m_inner.T
    m_inner *= 0.5
    return m_inner, q_inner
