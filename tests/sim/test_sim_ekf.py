"""The vectorised pair EKF against filterpy's ExtendedKalmanFilter, and the EKF in the loop."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter

from hybrid.config import load_config
from sim import ekf
from sim.batch import SimulationOptions, simulate
from sim.controllers import wrap_angle

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


class _PairFilter(ExtendedKalmanFilter):
    """filterpy's EKF with our nonlinear process (predict_x) and Jacobian set before predicting."""

    def __init__(self, x0, P0, Q, R, d, dt):
        super().__init__(dim_x=5, dim_z=2)
        self.x = x0.reshape(5, 1).copy()
        self.P = P0.copy()
        self.Q, self.R, self.d, self.dt = Q, R, d, dt

    def predict_with(self, v_j, w_j):
        xf = self.x[:, 0]
        self.F = ekf.process_jacobian(xf, v_j, w_j, self.dt)
        self._u = (v_j, w_j)
        self.predict()

    def predict_x(self, u=0):
        xf = self.x[:, 0]
        self.x = (xf + self.dt * ekf.process_model(xf, *self._u, self.d)).reshape(5, 1)


def _hj(x):
    return ekf.measurement_jacobian(x[:, 0])


def _hx(x):
    return ekf.measurement_model(x[:, 0]).reshape(2, 1)


def _residual(a, b):
    y = a - b
    y[1] = wrap_angle(y[1])
    return y


@pytest.mark.parametrize("form", ["matrix", "components"])
def test_ekf_matches_filterpy_to_1e9(form):
    """Both implementations (matrix reference and the simulator's component bank) vs filterpy."""
    rng = np.random.default_rng(11)
    n_pairs, steps, dt, d = 4, 300, 1 / 30, 0.1
    opts = ekf.EKFOptions()
    Q = ekf.process_noise(opts, dt)
    R = ekf.measurement_noise(opts, 0.01, math.radians(0.5))
    # a true leader/follower relative motion to produce plausible measurements
    x_true = np.column_stack([rng.uniform(-1.5, -0.5, n_pairs), rng.uniform(-0.5, 0.5, n_pairs),
                              rng.uniform(-0.5, 0.5, n_pairs), rng.uniform(0.2, 0.6, n_pairs),
                              rng.uniform(-0.2, 0.2, n_pairs)])
    z0 = ekf.measurement_model(x_true) + rng.normal(0, [0.01, 0.01], (n_pairs, 2))
    x, P = ekf.initial_state(z0, np.ones(n_pairs, bool), 0.5, opts)
    refs = [_PairFilter(x[p], P[p], Q, R, d, dt) for p in range(n_pairs)]
    for _ in range(steps):
        v_j, w_j = rng.uniform(0.2, 0.6, n_pairs), rng.uniform(-0.5, 0.5, n_pairs)
        x_true = x_true + dt * ekf.process_model(x_true, v_j, w_j, d)
        z = ekf.measurement_model(x_true) + rng.normal(0, [0.01, 0.01], (n_pairs, 2))
        z[:, 1] = wrap_angle(z[:, 1])
        valid = rng.random(n_pairs) > 0.1  # dropped detections: predict only
        if form == "matrix":
            x, P = ekf.ekf_predict(x, P, v_j, w_j, d, dt, Q)
            x, P, _ = ekf.ekf_update(x, P, z, valid, R)
        else:
            X, Pc = ekf.to_components(x, P)
            X, Pc = ekf.predict_components(X, Pc, v_j, w_j, d, dt, np.diag(Q))
            X, Pc = ekf.update_components(X, Pc, z[:, 0], z[:, 1], valid, R[0, 0], R[1, 1])
            x, P = ekf.from_components(X, Pc, (n_pairs,))
        for p, ref in enumerate(refs):
            ref.predict_with(v_j[p], w_j[p])
            if valid[p]:
                ref.update(z[p].reshape(2, 1), _hj, _hx, R=R, residual=_residual)
    for p, ref in enumerate(refs):
        np.testing.assert_allclose(x[p], ref.x[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(P[p], ref.P, rtol=0, atol=1e-9)


def test_forward_projection_is_an_equivalent_state():
    x = np.array([[1.0, 0.5, 0.3, -0.4, 0.1]])
    P = np.diag([1.0, 2.0, 3.0, 0.01, 5.0])[None] + 0.001
    x2, P2 = ekf.enforce_forward(x, P)
    f1 = ekf.process_model(x, 0.3, 0.2, 0.1)
    f2 = ekf.process_model(x2, 0.3, 0.2, 0.1)
    np.testing.assert_allclose(f1[..., :2], f2[..., :2])  # identical relative motion
    assert x2[0, 3] == 0.4 and np.isclose(wrap_angle(x2[0, 2] - 0.3 - np.pi), 0)
    np.testing.assert_allclose(np.linalg.eigvalsh(P2), np.linalg.eigvalsh(P))
    # an uncertain negative speed is left alone (a flip would discard a correct heading)
    x3, _ = ekf.enforce_forward(x, np.diag([1.0, 1.0, 1.0, 1.0, 1.0])[None])
    np.testing.assert_array_equal(x3, x)


def test_ekf_in_the_loop_reaches_the_formation():
    f = load_config(EXAMPLES / "sbc_experiment.yaml")
    res = simulate(f, SimulationOptions(ekf=True, duration=40.0))
    l, psi = res.separation("R1", "R2", 0.1)
    tail = slice(-300, None)  # the last 10 s
    assert abs(np.mean(l[tail, 0]) - 0.6) < 0.02
    assert abs(math.degrees(np.mean(wrap_angle(psi[tail, 0] - math.pi)))) < 3.0
    err = res.estimates[150:, 0, 0] - res.truth[150:, 0, 0]
    assert np.sqrt(np.mean(err[:, 3] ** 2)) < 0.1  # leader speed
    assert math.degrees(np.sqrt(np.mean(wrap_angle(err[:, 2]) ** 2))) < 8.0  # relative heading


def test_in_place_blocks_are_bit_identical_to_the_component_functions():
    """ComponentWork (the simulator's hot loop) = predict, update, forward and outputs_from_components."""
    rng = np.random.default_rng(3)
    M, dt = 1000, 1 / 30
    x = np.column_stack([rng.uniform(-2, 2, M), rng.uniform(-2, 2, M), rng.uniform(-4, 4, M),
                         rng.uniform(-0.6, 0.6, M), rng.uniform(-0.3, 0.3, M)])
    A = rng.standard_normal((M, 5, 5)) * 0.1
    X, Pc = ekf.to_components(x, A @ A.transpose(0, 2, 1) + 0.01 * np.eye(5))
    v_j, w_j, d = rng.uniform(0, 0.6, M), rng.uniform(-0.5, 0.5, M), np.full(M, 0.1)
    q = np.diag(ekf.process_noise(ekf.EKFOptions(), dt)).copy()
    z_r, z_b, valid = rng.uniform(0.1, 3, M), rng.uniform(-np.pi, np.pi, M), rng.random(M) > 0.2
    X1, P1 = ekf.predict_components(X, Pc, v_j, w_j, d, dt, q)
    X1, P1 = ekf.update_components(X1, P1, z_r, z_b, valid, 1e-4, 3e-4)
    X1, P1 = ekf.forward_components(X1, P1)
    assert (X1[3] != X[3]).any()  # the forward projection did flip some
    for block in (M, 300, 7):
        X2, P2, out, tot = X.copy(), Pc.copy(), np.empty((4, M)), np.empty(M)
        ekf.ComponentWork(block).step(X2, P2, v_j, w_j, d, dt, q, z_r, z_b, valid, 1e-4, 3e-4, outputs=out,
                                      totals=tot)
        np.testing.assert_array_equal(X2, X1)
        np.testing.assert_array_equal(P2, P1)
        for a, b in zip(out, ekf.outputs_from_components(X1)[:4], strict=True):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_allclose(tot, X1.sum(axis=0) + P1.sum(axis=0), rtol=1e-12)
