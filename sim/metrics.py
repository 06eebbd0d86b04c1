"""Figures of merit of a simulation: outputs per controller, final values, recovery after holds."""

from __future__ import annotations

import math

import numpy as np

from hybrid.formation import Formation

from .batch import SimulationResult
from .controllers import wrap_angle
from .kinds import SIM_KINDS

__all__ = ["controller_outputs", "final_outputs", "final_shape", "hold_recovery", "estimation_errors", "summary"]


def controller_outputs(result: SimulationResult, formation: Formation, name: str) -> dict[str, np.ndarray]:
    """True outputs of controller ``name`` over time, each (S+1, N), with their desired values.

    SBC: ``l``, ``psi``; SSC: ``l_<leader>`` for both leaders; SDoC: ``l``, ``delta``. Returns
    ``{output: array}`` and ``{output + "_d": desired}`` entries; AutonNavig has no outputs.
    """
    if result.poses is None:
        raise ValueError("simulate with record=True to get outputs")
    ctrl = formation.controller(name)
    j = result.robot_index(ctrl.robot)
    d = formation.robot(ctrl.robot).d
    poses = result.poses
    return SIM_KINDS[ctrl.kind].outputs(ctrl, formation, poses, result.robot_index, j, d)


def final_outputs(result: SimulationResult, formation: Formation, copy: int = 0) -> dict[str, dict]:
    """Final true outputs and their errors for every SBC/SSC/SDoC controller (angles in degrees)."""
    report = {}
    for ctrl in formation.controllers:
        outs = controller_outputs(result, formation, ctrl.name)
        if not outs:
            continue
        entry = {"type": ctrl.kind, "robot": ctrl.robot}
        for key, value in outs.items():
            if key.endswith("_d"):
                continue
            final = float(value[-1, copy])
            desired = float(outs[key + "_d"])
            if key == "psi":
                err = float(wrap_angle(desired - final))
                entry["psi_deg"] = math.degrees(desired - err)  # on the branch of psi_d, e.g. 180.7 not -179.3
                entry["psi_d_deg"] = math.degrees(desired)
                entry["psi_error_deg"] = math.degrees(err)
            else:
                entry[key] = final
                entry[key + "_d"] = desired
                entry[key + "_error"] = desired - final
        report[ctrl.name] = entry
    return report


def hold_recovery(result: SimulationResult, formation: Formation, copy: int = 0, tol_l: float = 0.05,
                  tol_psi: float = math.radians(5.0)) -> list[dict]:
    """Per hold: peak output error, and the time from the hold's end until the held robot's separation and
    bearing (controllers with a bearing output: SBC) are back within ``tol_l`` / ``tol_psi`` for good
    (None if never)."""
    out = []
    times = result.times
    for hold in formation.simulation.disturbances:
        f = result.followers.index(hold.robot) if hold.robot in result.followers else None
        if f is None or result.active is None:
            continue
        start_k = int(np.searchsorted(times, hold.start))
        end = hold.start + hold.duration
        end_k = int(np.searchsorted(times, end))
        cname = result.palettes[f][int(result.active[min(start_k, len(times) - 1), copy, f])]
        ctrl = formation.controller(cname)
        entry = {"robot": hold.robot, "start": hold.start, "duration": hold.duration, "controller": cname}
        outs = controller_outputs(result, formation, cname)
        errors = SIM_KINDS[ctrl.kind].recovery_errors(ctrl, outs)
        if errors is not None:
            el, ep = (e[:, copy] for e in errors)
            ok = (el < tol_l) & (ep < tol_psi)
            entry["separation_before"] = float(outs["l"][max(start_k - 1, 0), copy])
            entry["peak_separation_error"] = float(el[start_k:].max()) if start_k < len(el) else 0.0
            entry["peak_bearing_error_deg"] = math.degrees(float(ep[start_k:].max())) if start_k < len(ep) else 0.0
            bad_after = np.flatnonzero(~ok[end_k:])
            if end_k >= len(ok):
                entry["recovery_time"] = None
            elif len(bad_after) == 0:
                entry["recovery_time"] = 0.0
            elif bad_after[-1] == len(ok) - end_k - 1:
                entry["recovery_time"] = None  # still out of tolerance at the end
            else:
                entry["recovery_time"] = float(times[end_k + bad_after[-1] + 1] - end)
        out.append(entry)
    return out


def estimation_errors(result: SimulationResult, copy: int | None = None, settle: float = 5.0) -> dict:
    """RMS and max |error| of the EKF estimates (e_theta in degrees) after ``settle`` seconds, per pair."""
    if result.estimates is None:
        return {}
    k0 = min(int(np.searchsorted(result.times, settle)), len(result.times) // 2)  # a run shorter than settle
    err = result.estimates[k0:] - result.truth[k0:]
    err[..., 2] = wrap_angle(err[..., 2])
    if copy is not None:
        err = err[:, copy:copy + 1]
    out = {}
    for p, (leader, follower) in enumerate(result.pairs):
        e = err[:, :, p]
        out[f"{leader}->{follower}"] = {
            "rms_v": float(np.sqrt(np.mean(e[..., 3] ** 2))), "rms_w": float(np.sqrt(np.mean(e[..., 4] ** 2))),
            "rms_e_theta_deg": math.degrees(float(np.sqrt(np.mean(e[..., 2] ** 2)))),
            "rms_range": float(np.sqrt(np.mean(e[..., 0] ** 2 + e[..., 1] ** 2))),
            "max_abs_e_theta_deg": math.degrees(float(np.max(np.abs(e[..., 2])))),
        }
    return out


def summary(result: SimulationResult, formation: Formation, copy: int = 0) -> dict:
    """A JSON-ready report of one copy (plus counts over all copies)."""
    seq = result.mode_sequence(copy) if result.mode_index is not None else []
    return {
        "formation": result.formation,
        "seed": result.seed,
        "dt": result.dt,
        "substeps": result.substeps,
        "ekf": result.ekf,
        "copies": result.n_copies,
        "duration": float(result.times[-1]),
        "versions": result.versions,
        "final_outputs": final_outputs(result, formation, copy) if result.poses is not None else {},
        "final_shape": final_shape(result, formation, copy),
        "final_mode": result.mode_names[int(result.mode_index[-1, copy])] if result.mode_index is not None else None,
        "mode_sequence": [{"time": t, "mode": m} for t, m in seq],
        "switches": [vars(e) for e in result.switches if e.copy == copy],
        "chattering": [vars(e) for e in result.chattering if e.copy == copy],
        "singularities": [vars(e) for e in result.singularities if e.copy == copy],
        "event_counts": result.event_counts,
        "min_obstacle_clearance": {r: float(result.min_clearance[copy, k]) for k, r in enumerate(result.robots)
                                   if np.isfinite(result.min_clearance[copy, k])},
        "collision": bool(np.any(result.min_clearance[copy] < 0)),
        "hold_recovery": hold_recovery(result, formation, copy),
        "estimation_errors_after_5s": estimation_errors(result, copy),
        "nonfinite": bool(result.nonfinite[copy]),
        "nonfinite_copies": [int(n) for n in np.flatnonzero(result.nonfinite)],
    }


def final_shape(result: SimulationResult, formation: Formation, copy: int = 0) -> dict[str, dict]:
    """Where every follower of the desired mode ends, seen from each of its leaders, and on which side.

    Per follower robot: for every leader of its desired-mode controller, the final distance of the
    follower's controlled point from the leader's centre [m] and its bearing in the leader's frame [deg,
    in [0, 360)]; for a controller with two leaders and a ``side`` (SSC), the sign of the orientation of
    the triangle (leader 0, leader 1, follower point) and the side it names (``left``: the point is left of
    the directed line from leader 0 to leader 1, as the certificates' ``side``), beside the config's.
    """
    index = {r: k for k, r in enumerate(result.robots)}
    poses = result.final_poses[copy]
    desired = formation.mode(formation.desired_mode)
    out = {}
    for robot, cname in desired.assignment:
        ctrl = formation.controller(cname)
        leaders = tuple(ctrl.leaders)
        if not leaders:
            continue
        x, y, th = poses[index[robot]]
        d = formation.robot(robot).d
        px, py = x + d * math.cos(th), y + d * math.sin(th)
        entry = {"controller": cname, "kind": ctrl.kind, "from": {}}
        for leader in leaders:
            lx, ly, lth = poses[index[leader]]
            entry["from"][leader] = {"distance": float(math.hypot(px - lx, py - ly)),
                                     "bearing_deg": math.degrees(math.atan2(py - ly, px - lx) - lth) % 360.0}
        side = getattr(ctrl, "side", None)
        if side is not None and len(leaders) == 2:
            (ax, ay, _), (bx, by, _) = poses[index[leaders[0]]], poses[index[leaders[1]]]
            cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
            entry["orientation"] = float(cross)
            entry["side"] = "left" if cross > 0 else "right"
            entry["config_side"] = side
        out[robot] = entry
    return out
