"""Distance and boundary tangent of obstacles, vectorised over points.

For SDoC (eqs. (9)-(12) of the paper) the follower needs ``delta``, the distance from its
controlled point ``P_j`` to the obstacle, and ``theta_0``, the direction of the virtual robot
``R_0`` moving along the boundary at the nearest point. With the outward normal
``n = (P_j - nearest) / delta`` we define ``theta_0`` by ``n = (sin theta_0, -cos theta_0)``, so
that ``delta' = v_j sin(theta_0 - theta_j) - d w_j cos(theta_0 - theta_j)`` exactly as in (9).

Distances are signed: negative inside an obstacle (a collision), the normal still pointing out.
"""

from __future__ import annotations

import numpy as np

from hybrid.formation import CircleObstacle, Obstacle, PolygonObstacle

__all__ = ["obstacle_distance", "nearest_obstacle"]


def obstacle_distance(obstacle: Obstacle, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed distance and boundary tangent direction ``theta_0`` from ``points`` to one obstacle.

    Parameters
    ----------
    obstacle : CircleObstacle or PolygonObstacle
    points : ndarray, shape (..., 2)

    Returns
    -------
    delta : ndarray, shape (...)
        Signed distance (negative inside).
    theta0 : ndarray, shape (...)
        Tangent direction with outward normal ``(sin theta0, -cos theta0)``.
    """
    points = np.asarray(points, dtype=float)
    if isinstance(obstacle, CircleObstacle):
        rel = points - np.asarray(obstacle.center)
        dist = np.hypot(rel[..., 0], rel[..., 1])
        # at the centre any direction is a normal; pick +x rather than dividing by zero
        safe = np.where(dist > 0, dist, 1.0)
        nx = np.where(dist > 0, rel[..., 0] / safe, 1.0)
        ny = np.where(dist > 0, rel[..., 1] / safe, 0.0)
        delta = dist - obstacle.radius
    elif isinstance(obstacle, PolygonObstacle):
        delta, nx, ny = _polygon(np.asarray(obstacle.vertices, dtype=float), points)
    else:  # pragma: no cover - the model has only these two kinds
        raise TypeError(f"unknown obstacle {obstacle!r}")
    theta0 = np.arctan2(nx, -ny)
    return delta, theta0


def _polygon(verts: np.ndarray, points: np.ndarray):
    a = verts
    b = np.roll(verts, -1, axis=0)
    edge = b - a  # (E, 2)
    p = points[..., None, :]  # (..., 1, 2)
    t = np.clip(np.sum((p - a) * edge, axis=-1) / np.sum(edge * edge, axis=-1), 0.0, 1.0)
    nearest = a + t[..., None] * edge  # (..., E, 2)
    diff = p - nearest
    dist_e = np.hypot(diff[..., 0], diff[..., 1])
    k = np.argmin(dist_e, axis=-1)
    dist = np.take_along_axis(dist_e, k[..., None], axis=-1)[..., 0]
    dx = np.take_along_axis(diff[..., 0], k[..., None], axis=-1)[..., 0]
    dy = np.take_along_axis(diff[..., 1], k[..., None], axis=-1)[..., 0]
    # even-odd crossing test for "inside"
    px, py = points[..., 0, None], points[..., 1, None]
    ax, ay, bx, by = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
    straddle = (ay > py) != (by > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = ax + (py - ay) * (bx - ax) / (by - ay)
    inside = np.sum(straddle & (px < x_cross), axis=-1) % 2 == 1
    sign = np.where(inside, -1.0, 1.0)
    safe = np.where(dist > 0, dist, 1.0)
    # the outward normal: away from the boundary point when outside, towards it when inside
    nx = np.where(dist > 0, sign * dx / safe, 1.0)
    ny = np.where(dist > 0, sign * dy / safe, 0.0)
    return sign * dist, nx, ny


def nearest_obstacle(obstacles, points: np.ndarray):
    """Signed distance, tangent direction and index of the nearest of ``obstacles``.

    Returns ``(inf, 0, -1)`` arrays when there are no obstacles.
    """
    points = np.asarray(points, dtype=float)
    shape = points.shape[:-1]
    best = np.full(shape, np.inf)
    theta0 = np.zeros(shape)
    index = np.full(shape, -1, dtype=int)
    for n, ob in enumerate(obstacles):
        delta, th = obstacle_distance(ob, points)
        closer = delta < best
        best = np.where(closer, delta, best)
        theta0 = np.where(closer, th, theta0)
        index = np.where(closer, n, index)
    return best, theta0, index
