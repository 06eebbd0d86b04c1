"""certify_controllers on several processes: the cascade in waves, the same results as one process."""

from __future__ import annotations

import pytest

from hybrid.config import load_config_text
from verify.cli import main
from verify.formation.domains import certify_controllers

# two followers of R1 (one wave), and R4 following R2 (the next wave)
CONFIG = """
name: waves
seed: 2
robots:
  - {name: R1, pose: [0.0, 0.0, 0.0], d: 0.1}
  - {name: R2, pose: [-1.0, 0.6, 0.0], d: 0.1, v_max: 2.0, w_max: 8.0}
  - {name: R3, pose: [-1.0, -0.6, 0.0], d: 0.1, v_max: 2.0, w_max: 8.0}
  - {name: R4, pose: [-2.0, 0.6, 0.0], d: 0.1, v_max: 2.0, w_max: 8.0}
reference: {robot: R1, v: "0.5", w: "0"}
controllers:
  SB12: {type: SBC, robot: R2, leader: R1, l_d: 1.0, psi_d: 150.0, k1: 1.0, k2: 1.0}
  SB13: {type: SBC, robot: R3, leader: R1, l_d: 1.0, psi_d: 210.0, k1: 1.0, k2: 1.0}
  SB24: {type: SBC, robot: R4, leader: R2, l_d: 1.0, psi_d: 180.0, k1: 1.0, k2: 1.0}
sensors: {r1: 1.5, r2: 3.0, rate: 30, range_noise: 0.01, bearing_noise: 0.5, dropout: 0.0}
modes:
  v: {R2: SB12, R3: SB13, R4: SB24}
desired_mode: v
initial_mode: v
assumptions: {V_min: 0.45, V_max: 0.55, W_max: 0.1, c1: 0.5, c2: 0.5, eps1: 0.05, eps2: 5.0}
simulation: {duration: 20.0, substeps: 2}
"""


def _content(results):
    """Everything but the timings: verdicts, regions, envelopes, scans, and each certificate's claim and proof."""
    def interval(g):
        return None if g is None else (g.lower, g.upper, g.outer_lower, g.outer_upper, g.worst, g.certificate.claim)

    return {name: (r.verdict, r.reason, r.domain, r.goal, r.envelope, r.scans, interval(r.goal_interval),
                   [(tag, c.claim, c.identities) for tag, c in r.certificates]) for name, r in results.items()}


def test_two_processes_give_the_results_of_one_in_its_order():
    formation = load_config_text(CONFIG, "waves.yaml")
    said: list[str] = []
    one = certify_controllers(formation)
    two = certify_controllers(formation, workers=2, progress=said.append)
    assert list(two) == list(one) == ["SB12", "SB13", "SB24"]
    assert _content(two) == _content(one)
    assert one["SB12"].verdict.name == one["SB13"].verdict.name == "CERTIFIED"
    # R2 and R3 follow R1 only: one wave on two processes; R4 waits for R2's envelope
    assert said == ["certifying SB12, SB13 on 2 processes", "certifying SB24 (SBC) of R4"]


def test_workers_must_be_positive(tmp_path, capsys):
    with pytest.raises(ValueError, match="at least 1"):
        certify_controllers(load_config_text(CONFIG, "waves.yaml"), workers=0)
    config = tmp_path / "waves.yaml"
    config.write_text(CONFIG)
    code = main(["check-composition", str(config), "--workers", "0"])
    err = capsys.readouterr().err
    assert code == 2 and "--workers 0: must be at least 1" in err and len(err.strip().splitlines()) == 1
