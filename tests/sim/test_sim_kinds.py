"""The simulator's per-kind facets (sim.kinds): registry, whole-run goal targets, CLI bad-input errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hybrid.config import load_config
from sim.kernels import KIND_NAV, KIND_SBC, KIND_SDOC, KIND_SSC
from sim.kinds import SIM_KINDS, sampled_kinds, sim_kind
from sim.montecarlo import place_initial_states, relative_state, sampled_kind, state_names
from sim.run_montecarlo import GoalTarget, goal_checks, goal_target
from verify.campaign import CampaignInputError, StoreMismatchError
from verify.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_every_kind_of_every_example_has_a_facet_with_its_own_kernel_code():
    assert set(SIM_KINDS) == {"SBC", "SSC", "SDoC", "AutonNavig"}
    assert all(name == kind.name for name, kind in SIM_KINDS.items())
    assert {k.kernel_code for k in SIM_KINDS.values()} == {KIND_SBC, KIND_SSC, KIND_SDOC, KIND_NAV}
    assert sampled_kinds() == ("SBC", "SSC")
    for path in sorted(EXAMPLES.glob("*.yaml")):
        for ctrl in load_config(path).controllers:
            assert sim_kind(ctrl).name == ctrl.kind
            # the numpy law reports one value per quantity the supervisor checks
            assert len(sim_kind(ctrl).report_quantities) in (0, 1, 2)


def test_a_kind_without_a_region_is_refused_by_name():
    f = load_config(EXAMPLES / "three_robots.yaml")
    for name in ("AVOID3", "NAV3"):
        with pytest.raises(ValueError, match=rf"'{name}'.*no Monte Carlo region \(SBC/SSC only\)"):
            state_names(f.controller(name))
    assert sampled_kind(f.controller("SB12")) is SIM_KINDS["SBC"]


@pytest.mark.parametrize("name", ["SB13", "S13S23"])
def test_placement_and_relative_state_are_inverse_for_each_sampled_kind(name):
    f = load_config(EXAMPLES / "three_robots.yaml")
    ctrl = f.controller(name)
    states = np.array([sampled_kind(ctrl).goal_state(ctrl)]) + np.array([[0.05, -0.04, 0.2]])
    poses, valid = place_initial_states(f, ctrl, states)
    assert valid.all()
    back = relative_state(ctrl, poses, [r.name for r in f.robots], f.robot(ctrl.robot).d)
    assert np.allclose(back, states, atol=1e-12)


def test_goal_targets_of_the_whole_run_check():
    f = load_config(EXAMPLES / "three_robots.yaml")
    sbc, ssc = f.controller("SB12"), f.controller("S13S23")
    t = goal_target("R2", sbc, 0.05, math.radians(4.0), math.radians(20.0))
    assert t == GoalTarget("R2", "SB12", "SBC", ("R1",), (sbc.l_d,), 0.05, math.radians(20.0), sbc.psi_d,
                           math.radians(4.0), None)
    u = goal_target("R3", ssc, 0.02, 0.0, math.radians(15.0))  # an SSC goal bounds no bearing
    assert u == GoalTarget("R3", "S13S23", "SSC", ("R1", "R2"), tuple(ssc.l_d), 0.02, math.radians(15.0), 0.0,
                           math.pi, ssc.side)
    assert goal_target("R3", f.controller("NAV3"), 0.1, 0.1, 0.1) is None
    assert goal_target("R3", f.controller("AVOID3"), 0.1, 0.1, 0.1) is None


def test_goal_checks_bound_the_bearing_of_an_sbc_only():
    f = load_config(EXAMPLES / "three_robots.yaml")
    sbc = f.controller("SB12")
    at_goal, _ = place_initial_states(f, sbc, np.array([[sbc.l_d, sbc.psi_d, 0.0]]))
    off, _ = place_initial_states(f, sbc, np.array([[sbc.l_d, sbc.psi_d + math.radians(10.0), 0.0]]))
    tight = goal_target("R2", sbc, 0.01, math.radians(5.0), math.radians(5.0))
    loose = goal_target("R2", sbc, 0.01, math.radians(15.0), math.radians(5.0))
    assert goal_checks(f, at_goal, (tight,))[0].all()
    assert not goal_checks(f, off, (tight,))[0].any()  # bearing 10 deg off, 5 allowed
    assert goal_checks(f, off, (loose,))[0].all()


@pytest.mark.parametrize("error, code", [(CampaignInputError("--workers: must be an integer >= 1"), 2),
                                         (StoreMismatchError("a store of another campaign"), 2),
                                         (ValueError("a bug, not the user's input"), None)])
def test_the_cli_takes_campaign_errors_as_bad_input_and_lets_bugs_through(monkeypatch, capsys, error, code):
    import verify.commands.simulate as verb

    def fail(args):
        raise error

    monkeypatch.setattr(verb, "run", fail)
    argv = ["simulate", str(EXAMPLES / "three_robots.yaml")]
    if code is None:
        with pytest.raises(ValueError, match="a bug"):
            main(argv)
    else:
        assert main(argv) == code
        assert capsys.readouterr().err == f"error: {error}\n"
