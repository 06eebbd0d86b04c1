"""Sampled-loop certificates (zero-order hold, estimation errors): verdicts, T*, soundness by simulation."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from hybrid.config import ConfigError, load_config
from proofs.checker import check_certificate
from proofs.verdict import Verdict
from sim.controllers import relative_geometry, sbc_law, wrap_angle
from verify.formation.domains import DomainOptions, certify_sbc, reference_envelope
from verify.formation.sampled import (
    SampledOptions,
    _chain,
    certify_sampled,
    certify_sampled_sbc,
    loop_assumptions,
)

ROOT = Path(__file__).resolve().parents[3]
THREE = ROOT / "examples" / "three_robots.yaml"
FAST = DomainOptions(grid=2000, box_steps=6)
QUICK = SampledOptions(bisection=5)


@pytest.fixture(scope="module")
def three():
    return load_config(THREE)


@pytest.fixture(scope="module")
def ideal(three):
    """Idealised-loop results of the three SBCs (SB23 with SB12's certified goal envelope as its leader's)."""
    env = reference_envelope(three)
    sb12 = certify_sbc(three, three.controller("SB12"), env, FAST)
    sb13 = certify_sbc(three, three.controller("SB13"), env, FAST, need_envelope=False)
    sb23 = certify_sbc(three, three.controller("SB23"), sb12.envelope, FAST, need_envelope=False)
    return {"SB12": sb12, "SB13": sb13, "SB23": sb23}


def test_at_two_hertz_no_sbc_follower_is_certified(three, ideal):
    slow = replace(three, sensors=replace(three.sensors, rate=2.0))
    out = certify_sampled(slow, ideal, options=QUICK)
    assert set(out) == {"SB12", "SB13", "SB23"}
    for name, res in out.items():
        assert res.verdict is not Verdict.CERTIFIED, name
        assert res.assumptions.period == 0.5
        assert res.t_star is None or res.t_star < 0.5, name
        assert res.reason  # says why (the period beyond T*, the leader's envelope, ...)


def test_fast_exact_sampling_certifies_sb12_and_t_star_is_a_threshold(three, ideal):
    loop = replace(loop_assumptions(three, 1e-3), range_error=0.0, bearing_error=0.0, heading_error=0.0,
                   v_error=0.0, w_error=0.0)
    res = certify_sampled_sbc(three, three.controller("SB12"), ideal["SB12"], reference_envelope(three), loop, QUICK)
    assert res.verdict is Verdict.CERTIFIED, res.reason
    for name, cert in res.certificates:
        assert check_certificate(cert).valid, name
    assert res.goal[2] < res.domain[2] and res.goal[0] <= res.domain[0]
    assert res.t_star is not None and res.t_star >= 1e-3
    # beyond T* the chain fails (it is the threshold the bisection found, not a lucky point)
    assert not _chain(three, three.controller("SB12"), ideal["SB12"], reference_envelope(three),
                      replace(loop, period=res.t_star * 2.5), QUICK, False)[0]
    # noise only makes it harder: the configured estimation errors shrink T*
    noisy = certify_sampled_sbc(three, three.controller("SB12"), ideal["SB12"], reference_envelope(three),
                                replace(loop_assumptions(three, 1e-3), heading_error=0.0, v_error=0.0, w_error=0.0,
                                        range_error=0.01, bearing_error=math.radians(0.5)), QUICK)
    assert noisy.t_star is None or noisy.t_star <= res.t_star * 1.05
    if noisy.verdict is Verdict.CERTIFIED:  # ... and its goal (an ultimate bound) is wider
        assert noisy.goal[0] > res.goal[0] and noisy.goal[2] > res.goal[2]


def test_the_sampled_certificate_holds_for_a_simulated_sampled_noisy_loop(three, ideal):
    """Independent check: the zero-order-hold loop with bounded noise, from the sampled domain's edge."""
    T = 1e-3
    loop = replace(loop_assumptions(three, T), range_error=0.005, bearing_error=math.radians(0.3), heading_error=0.0,
                   v_error=0.0, w_error=0.0)
    ctrl = three.controller("SB12")
    res = certify_sampled_sbc(three, ctrl, ideal["SB12"], reference_envelope(three), loop, QUICK)
    assert res.verdict is Verdict.CERTIFIED, res.reason
    (dl, dpsi, de), (gl, gpsi, ge) = res.domain, res.goal
    rng = np.random.default_rng(7)
    n, d = 16, 0.1
    a = three.assumptions
    e0 = rng.uniform(-0.95, 0.95, n) * de
    el0, ep0 = rng.uniform(-0.9, 0.9, n) * dl, rng.uniform(-0.9, 0.9, n) * dpsi
    leader = np.zeros((n, 3))
    leader[:, 2] = rng.uniform(-np.pi, np.pi, n)
    l0, psi0 = ctrl.l_d - el0, ctrl.psi_d - ep0
    th_f = leader[:, 2] - e0
    follower = np.stack([leader[:, 0] + l0 * np.cos(leader[:, 2] + psi0) - d * np.cos(th_f),
                         leader[:, 1] + l0 * np.sin(leader[:, 2] + psi0) - d * np.sin(th_f), th_f], axis=1)
    v_i, w_i = np.full(n, a.V_min), np.zeros(n)
    sub, worst_late, worst_dom = 5, np.zeros(3), np.zeros(3)
    steps = int(25.0 / T)
    for k in range(steps):
        if k % 2000 == 0:
            v_i, w_i = rng.uniform(a.V_min, a.V_max, n), rng.uniform(-a.W_max, a.W_max, n)
        l, psi, gamma, e = relative_geometry(leader, follower, d)
        l_hat = l + rng.uniform(-1, 1, n) * loop.range_error
        g_hat = gamma + rng.uniform(-1, 1, n) * loop.bearing_error
        v, w, _ = sbc_law(l_hat, wrap_angle(g_hat - e), e, v_i, w_i, ctrl.l_d, ctrl.psi_d, ctrl.k1, ctrl.k2, d)
        for _ in range(sub):
            h = T / sub
            leader = leader + h * np.stack([v_i * np.cos(leader[:, 2]), v_i * np.sin(leader[:, 2]), w_i], axis=1)
            follower = follower + h * np.stack([v * np.cos(follower[:, 2]), v * np.sin(follower[:, 2]), w], axis=1)
        l, psi, _, e = relative_geometry(leader, follower, d)
        err = np.array([np.abs(ctrl.l_d - l).max(), np.abs(wrap_angle(ctrl.psi_d - psi)).max(), np.abs(e).max()])
        worst_dom = np.maximum(worst_dom, err)
        if k * T > 18.0:
            worst_late = np.maximum(worst_late, err)
    assert (worst_dom <= np.array([dl, dpsi, de]) * 1.001).all(), worst_dom
    assert (worst_late <= np.array([gl, gpsi, ge])).all(), (worst_late, (gl, gpsi, ge))


def test_estimation_block_is_read_and_bad_values_are_one_line_errors(tmp_path):
    f = load_config(THREE)
    est = f.assumptions.estimation
    assert est is not None and est.v_error > 0 and est.w_error > 0 and est.heading_error > 0
    loop = loop_assumptions(f)
    assert loop.period == pytest.approx(1 / f.sensors.rate) and loop.w_error == est.w_error
    assert "estimation" in loop.source
    data = yaml.safe_load(THREE.read_text())
    data["assumptions"]["estimation"]["v_error"] = -0.1
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert "\n" not in str(info.value) and "assumptions.estimation.v_error" in str(info.value)


def test_composition_rows_state_their_assumptions_and_t_star():
    from verify.commands.check_composition import format_report
    from verify.composition import CompositionOptions, check_composition, report_to_json

    f = load_config(ROOT / "examples" / "sbc_experiment.yaml")
    report = check_composition(f, "sbc_experiment", CompositionOptions(domains=FAST, switched=False, sampled=True))
    (row,) = report_to_json(report)["controllers"]
    a = row["assumptions"]
    assert a["sample_period_s"] is None and "idealised" in a["loop"] and "excluded" in a["saturation"]
    assert "R1: V_min=0.2" in a["leader_region"]
    assert "t_star" in row and row["sampled_loop"] is not None
    s = row["sampled_loop"]["assumptions"]
    assert s["sample_period_s"] == pytest.approx(1 / 30) and s["range_error_m"] == 0.025
    assert s["leader_w_error_rad_s"] == 0.15 and s["heading_error_deg"] == pytest.approx(8.0)
    assert row["sampled_loop"]["verdict"] in {"CERTIFIED", "INCONCLUSIVE"}
    if row["sampled_loop"]["verdict"] == "INCONCLUSIVE":
        assert row["sampled_loop"]["reason"]
    text = format_report(report)
    assert "T* =" in text and "idealised loop" in text


def test_a_period_just_above_the_bisections_t_star_is_decided_by_its_own_chain(three, ideal):
    """A coarse bisection stops at a grid point below the threshold; the config's period (between the two) is
    still CERTIFIED by its own exact chain, and becomes the proved T*."""
    loop = replace(loop_assumptions(three, 1 / 400), range_error=0.001, bearing_error=math.radians(0.05),
                   heading_error=math.radians(0.6), v_error=0.004, w_error=0.025)
    coarse = SampledOptions(bisection=4)
    res = certify_sampled_sbc(three, three.controller("SB12"), ideal["SB12"], reference_envelope(three), loop, coarse)
    assert res.verdict is Verdict.CERTIFIED, res.reason
    assert res.t_star is not None and res.t_star >= loop.period
    for name, cert in res.certificates:
        assert check_certificate(cert).valid, name
    # twice the period is beyond the threshold: not certified, and the reason names T*
    slow = certify_sampled_sbc(three, three.controller("SB12"), ideal["SB12"], reference_envelope(three),
                               replace(loop, period=2 * loop.period), coarse)
    assert slow.verdict is Verdict.INCONCLUSIVE and "T*" in slow.reason
