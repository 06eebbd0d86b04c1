"""Batch semantics: reproducibility, NaN handling, batch = singles, limits, the CLI verb."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from hybrid.config import load_config
from sim.batch import SimulationOptions, initial_poses, simulate
from verify.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _three():
    return load_config(EXAMPLES / "three_robots.yaml")


def test_same_seed_same_arrays_different_seed_different():
    f = _three()
    opts = SimulationOptions(n_copies=3, duration=4.0, seed=123)
    a, b = simulate(f, opts), simulate(f, opts)
    c = simulate(f, dataclasses.replace(opts, seed=124))
    np.testing.assert_array_equal(a.poses, b.poses)
    np.testing.assert_array_equal(a.estimates, b.estimates)
    np.testing.assert_array_equal(a.mode_index, b.mode_index)
    assert not np.array_equal(a.poses, c.poses)
    assert a.seed == 123 and c.seed == 124


def test_nan_is_flagged_and_frozen_without_touching_other_copies():
    f = _three()
    opts = SimulationOptions(n_copies=3, duration=3.0, seed=5)

    def inject(step, t, poses):
        if step == 30:
            poses[1, 2, 0] = np.nan

    clean = simulate(f, opts)
    hit = simulate(f, opts, disturb=inject)
    assert hit.nonfinite.tolist() == [False, True, False]
    assert np.isclose(hit.nonfinite_time[1], 31 / 30)
    assert np.isfinite(hit.poses).all()  # nothing non-finite propagated into the record
    np.testing.assert_array_equal(hit.poses[-1, 1], hit.poses[31, 1])  # frozen at its last finite state
    # the other copies are those of the clean run: copies do not interact (same random draws)
    np.testing.assert_array_equal(hit.poses[:, [0, 2]], clean.poses[:, [0, 2]])


def test_batch_equals_single_runs():
    f = _three()
    f = dataclasses.replace(f, sensors=dataclasses.replace(f.sensors, range_noise=0.0, bearing_noise=0.0))
    rng = np.random.default_rng(0)
    poses0 = initial_poses(f, 4)
    poses0[:, 2, :2] += rng.uniform(-0.5, 0.5, (4, 2))
    poses0[:, 1, 2] += rng.uniform(-0.5, 0.5, 4)
    for ekf in (False, True):
        opts = SimulationOptions(n_copies=4, duration=5.0, ekf=ekf)
        batch = simulate(f, opts, poses0=poses0)
        for n in range(4):
            single = simulate(f, dataclasses.replace(opts, n_copies=1), poses0=poses0[n:n + 1])
            np.testing.assert_allclose(batch.poses[:, n], single.poses[:, 0], rtol=0, atol=1e-12)
            np.testing.assert_array_equal(batch.mode_index[:, n], single.mode_index[:, 0])


def test_actuator_limits_hold():
    f = _three()
    res = simulate(f, SimulationOptions(duration=5.0))
    for r in f.robots:
        if r.v_max is not None:
            k = res.robot_index(r.name)
            assert np.abs(res.controls[:, :, k, 0]).max() <= r.v_max + 1e-12
            assert np.abs(res.controls[:, :, k, 1]).max() <= r.w_max + 1e-12


def test_switch_log_and_mode_names_agree():
    f = _three()
    res = simulate(f, SimulationOptions(n_copies=2, seed=3))
    for ev in res.switches:
        k = int(round(ev.time / res.dt))
        assert res.mode_names[res.mode_index[k, ev.copy]] == ev.mode
        f_idx = res.followers.index(ev.robot)
        assert res.palettes[f_idx][res.active[k, ev.copy, f_idx]] == ev.to_controller


def test_chattering_is_detected():
    """With delta0 > da (the original tuning) AVOID3 and S13S23 alternate at the guard boundary."""
    f = _three()
    ctrls = tuple(dataclasses.replace(c, delta0=0.45) if c.name == "AVOID3" else c for c in f.controllers)
    res = simulate(dataclasses.replace(f, controllers=ctrls), SimulationOptions(duration=18.0, ekf=False))
    assert res.chattering and res.chattering[0].robot == "R3"


def test_cli_simulate_writes_json_and_plot(tmp_path, capsys):
    out_json, out_png = tmp_path / "s.json", tmp_path / "s.png"
    code = main(["simulate", str(EXAMPLES / "sbc_experiment.yaml"), "--json", str(out_json), "--plot",
                 str(out_png), "--seed", "4", "--duration", "5"])
    assert code == 0
    data = json.loads(out_json.read_text())
    assert data["seed"] == 4 and data["ekf"] is True and "SB12" in data["final_outputs"]
    assert out_png.stat().st_size > 10_000
    assert "final SB12" in capsys.readouterr().out
    assert main(["simulate", str(EXAMPLES / "sbc_experiment.yaml"), "--plot", str(tmp_path / "x.pdf")]) == 2
    assert main(["simulate", str(tmp_path / "missing.yaml")]) == 2
    code = main(["simulate", str(EXAMPLES / "sbc_experiment.yaml"), "--no-ekf", "--duration", "2",
                 "--plot", str(tmp_path / "s.svg")])
    assert code == 0 and (tmp_path / "s.svg").read_text().startswith("<?xml")


def test_ssc_singularity_is_reported_and_inputs_stay_finite():
    f = _three()
    poses0 = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]])  # R3 collinear with R1, R2
    res = simulate(f, SimulationOptions(duration=0.5, ekf=False, fixed_controllers=(("R3", "S13S23"),)),
                   poses0=poses0)
    first = res.singularities[0]
    assert first.time == 0.0 and first.controller == "S13S23" and first.kind == "sin(gamma_jk-gamma_ik)"
    assert abs(first.value) < 1e-9
    assert np.isfinite(res.controls).all() and not res.nonfinite.any()


def test_block_size_and_threads_do_not_change_results():
    """The hot loops run on cache blocks (and optionally threads): every choice gives the same bits."""
    f = _three()
    rng = np.random.default_rng(2)
    poses0 = initial_poses(f, 37)
    poses0[:, 1:, :2] += rng.uniform(-0.2, 0.2, (37, 2, 2))
    for ekf in (True, False):
        opts = SimulationOptions(n_copies=37, duration=3.0, ekf=ekf, seed=9)
        ref = simulate(f, opts, poses0=poses0)
        for kw in ({"block_size": 5}, {"block_size": 16, "threads": 2}):
            other = simulate(f, dataclasses.replace(opts, **kw), poses0=poses0)
            np.testing.assert_array_equal(other.poses, ref.poses)
            np.testing.assert_array_equal(other.mode_index, ref.mode_index)
            if ekf:
                np.testing.assert_array_equal(other.estimates, ref.estimates)


def test_untracked_clearance_changes_nothing_else():
    """clearance=False leaves min_clearance at inf and every trajectory as it was, with the rules (whose
    obstacle guard still reads the distances) and with fixed controllers (where nothing reads them)."""
    f = _three()
    poses0 = initial_poses(f, 3)
    poses0[:, 1:, :2] += np.random.default_rng(2).uniform(-0.2, 0.2, (3, 2, 2))
    for fixed in ((), (("R2", "SB12"), ("R3", "SB13"))):
        opts = SimulationOptions(n_copies=3, seed=5, duration=3.0, fixed_controllers=fixed)
        tracked = simulate(f, opts, poses0=poses0)
        untracked = simulate(f, dataclasses.replace(opts, clearance=False), poses0=poses0)
        np.testing.assert_array_equal(untracked.poses, tracked.poses)
        np.testing.assert_array_equal(untracked.active, tracked.active)
        assert np.isfinite(tracked.min_clearance).all() and np.isinf(untracked.min_clearance).all()
