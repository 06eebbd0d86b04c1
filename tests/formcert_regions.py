"""Certified regions of the shipped configs, as numbers (from `verify check-composition --json`).

The transition, separation and run-claim tests decide set inclusions *between* regions; building the
regions by hand keeps them fast (certifying the controllers takes a minute). The end-to-end tests
(`tests/verify/test_run_claim.py`) run the real certification and check that it agrees with these numbers.
"""

from __future__ import annotations

import math

from proofs.verdict import Verdict
from verify.formation.domains import ControllerResult, Region
from verify.formation.kinds.ssc import SidedRegion


def _rho(deg: float) -> float:
    return 1.0 - math.cos(math.radians(deg))


def _sbc(name, robot, dom, goal):
    return ControllerResult(name, robot, "SBC", Verdict.CERTIFIED, "", Region(dom[0], math.radians(dom[1]), dom[2]),
                            Region(goal[0], math.radians(goal[1]), goal[2]), None)


def _ssc(name, robot, dom, goal, side):
    return ControllerResult(name, robot, "SSC", Verdict.CERTIFIED, "", SidedRegion(dom[0], 0.0, dom[1], side),
                            SidedRegion(goal[0], 0.0, goal[1], side), None)


def three_robot_results(side: str = "left", s13s23_e_l: float = 0.06240234375) -> dict[str, ControllerResult]:
    """SB12, SB13, SB23, S13S23 of examples/three_robots*.yaml (NAV3, AVOID3: no leader-following domain)."""
    return {
        "SB12": _sbc("SB12", "R2", (0.097998046875, 6.533203124995614, 0.999899),
                     (0.002, 0.1, 0.0006265988926246776)),
        "SB13": _sbc("SB13", "R3", (0.10546875, 7.0311927042500395, 0.999899), (0.002, 0.1, 0.030932394858917484)),
        "SB23": _sbc("SB23", "R3", (0.04921775, 3.281192704247115, 0.2758089579130926),
                     (0.002, 0.1, 0.11365673886883274)),
        "S13S23": _ssc("S13S23", "R3", (s13s23_e_l, 0.999899), (0.002, 0.10434235682539618), side),
    }


def diamond_results(side: str) -> dict[str, ControllerResult]:
    """tests/data/diamond_left.yaml / diamond_right.yaml (W_max 0: the leaders' goals are tight)."""
    return {
        "SB12": _sbc("SB12", "R2", (0.138, 9.23, _rho(89.99)), (0.002, 0.1, _rho(0.33))),
        "SB13": _sbc("SB13", "R3", (0.138, 9.23, _rho(89.99)), (0.002, 0.1, _rho(0.33))),
        "S24S34": _ssc("S24S34", "R4", (0.083, _rho(89.99)), (0.002, _rho(13.38)), side),
    }
