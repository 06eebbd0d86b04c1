"""The omnidirectional camera model: range and bearing between every pair of robots.

Robot ``b``'s camera sits on its controlled point ``P_b`` and sees robot ``a``'s centre ``C_a`` at
range ``|C_a - P_b|`` (the guard variable ``l_a_b``) and bearing ``atan2`` of ``C_a - P_b`` in
``b``'s frame. A detection exists only within ``r2``; it is lost with probability ``dropout``;
range and bearing carry independent Gaussian noise. All randomness comes from the caller's
seeded :class:`numpy.random.Generator`, drawn in a fixed order so that runs are reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybrid.formation import Sensors

from .controllers import wrap_angle

__all__ = ["CameraReading", "true_range_bearing", "observe", "observe_pairs"]


@dataclass(frozen=True)
class CameraReading:
    """One sample of every camera: arrays of shape (N, observer, target)."""

    range: np.ndarray
    bearing: np.ndarray
    detected: np.ndarray  # bool; the diagonal (a robot seeing itself) is False


def true_range_bearing(poses: np.ndarray, d: np.ndarray, trig=None):
    """Noise-free range and bearing, shape (N, observer, target), from poses (N, R, 3).

    ``trig`` optionally gives ``(cos, sin)`` of the headings, already known to the simulator.
    """
    th = poses[..., 2]
    c, s = trig if trig is not None else (np.cos(th), np.sin(th))
    px = poses[..., 0] + d * c
    py = poses[..., 1] + d * s
    dx = poses[:, None, :, 0] - px[:, :, None]  # C_target - P_observer
    dy = poses[:, None, :, 1] - py[:, :, None]
    rng = np.sqrt(dx * dx + dy * dy)  # hypot is several times slower here
    # bearing in the observer's frame: rotate by -theta first, so one arctan2 and no wrap are needed
    bearing = np.arctan2(-s[:, :, None] * dx + c[:, :, None] * dy, c[:, :, None] * dx + s[:, :, None] * dy)
    return rng, bearing


def observe(poses: np.ndarray, d: np.ndarray, sensors: Sensors, rng: np.random.Generator,
            trig=None) -> CameraReading:
    """Noisy detections of every robot by every robot's camera."""
    true_r, true_b = true_range_bearing(poses, d, trig)
    shape = true_r.shape
    # fixed draw order (range, bearing, dropout) keeps a seed's stream identical across versions
    noise_r = rng.standard_normal(shape)
    noise_b = rng.standard_normal(shape)
    keep = rng.random(shape) >= sensors.dropout
    n = shape[1]
    not_self = ~np.eye(n, dtype=bool)
    detected = (true_r < sensors.r2) & keep & not_self
    meas_r = np.maximum(true_r + sensors.range_noise * noise_r, 0.0)
    meas_b = wrap_angle(true_b + sensors.bearing_noise * noise_b)
    return CameraReading(meas_r, meas_b, detected)


def observe_pairs(poses: np.ndarray, d: np.ndarray, sensors: Sensors, rng: np.random.Generator,
                  observers: np.ndarray, targets: np.ndarray, trig=None) -> CameraReading:
    """Noisy detections of ``targets[k]`` by ``observers[k]`` only: arrays of shape (N, K).

    The simulator asks only for what some filter or guard uses (3 of the 9 ordered pairs of the
    three-robot example), which saves two thirds of the camera's cost and random draws.
    """
    th = poses[..., 2]
    c, s = trig if trig is not None else (np.cos(th), np.sin(th))
    co, so = c[:, observers], s[:, observers]
    # the arithmetic of true_range_bearing, in place (fewer temporaries; the same values)
    d_o = d[observers]
    dx = np.multiply(d_o, co)
    dx += poses[:, observers, 0]
    np.subtract(poses[:, targets, 0], dx, out=dx)  # C_target - P_observer
    dy = np.multiply(d_o, so)
    dy += poses[:, observers, 1]
    np.subtract(poses[:, targets, 1], dy, out=dy)
    true_r = np.multiply(dx, dx)
    tmp = np.multiply(dy, dy)
    true_r += tmp
    np.sqrt(true_r, out=true_r)
    num = np.negative(so)
    num *= dx
    np.multiply(co, dy, out=tmp)
    num += tmp
    den = np.multiply(co, dx, out=dx)
    np.multiply(so, dy, out=tmp)
    den += tmp
    true_b = np.arctan2(num, den, out=num)
    shape = true_r.shape
    noise_r = rng.standard_normal(shape)
    noise_b = rng.standard_normal(shape)
    keep = rng.random(shape) >= sensors.dropout
    detected = np.less(true_r, sensors.r2)
    detected &= keep
    noise_r *= sensors.range_noise
    noise_r += true_r
    meas_r = np.maximum(noise_r, 0.0, out=noise_r)
    noise_b *= sensors.bearing_noise
    noise_b += true_b
    meas_b = wrap_angle(noise_b)
    return CameraReading(meas_r, meas_b, detected)
