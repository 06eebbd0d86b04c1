"""Monte Carlo validation of each controller's region of attraction (ideal state and EKF in the loop).

For every SBC and SSC controller of a formation the engine samples initial *relative* states of the
controlled robot (SBC: ``(l, psi, e_theta)``; SSC: ``(l_ik, l_jk, e_theta)``, with
``e_theta = theta_leader - theta_follower`` of the first leader) uniformly inside a region and inside
a box around it, places the leader(s) on the reference trajectory in their desired shape, simulates
the follower under that controller (no switching), once with the true state and once with the EKF
in the loop, and reports

* the fraction of runs that stayed in the region and reached the goal (outputs within tolerance),
* **soundness alarms**: ideal runs that start inside a *certified* region and leave it or miss the
  goal (the command exits 1 and prints the seed, chunk and initial state to reproduce them),
* the empirical region-of-attraction volume (inside the outer box) against the region's volume,
* the EKF success rate and estimation-error statistics.

Regions follow the :class:`Region` protocol (``contains``, ``sample``, ``volume``). Today only
:class:`BoxRegion` exists as a default; a certified sublevel set ``{V(x) <= level}`` read from a
certificate file is a :class:`SublevelRegion` (see :func:`load_region` for the file format).

Work is cut into chunks (``chunk_size`` runs simulated together); chunk ``c`` of the ``k``-th
controller draws from ``Generator(PCG64(SeedSequence(seed, spawn_key=(k, c))))`` (the per-chunk
streams of :mod:`verify.campaign`, one family per controller), so a run is reproduced from
``(seed, controller, chunk, index)`` alone (:func:`reproduce_alarm`) and memory is bounded by the
chunk size whatever the number of runs.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from hybrid.errors import InputError
from hybrid.formation import SBC, SSC, Formation, ssc_point

from .batch import SimulationOptions, simulate, versions
from .controllers import relative_geometry, wrap_angle
from .ekf import EKFOptions
from .supervisor import SupervisorOptions

__all__ = ["Region", "BoxRegion", "SublevelRegion", "RegionFileError", "load_region", "default_region",
           "MonteCarloOptions", "equilibrium_heading_range", "ControllerReport", "MonteCarloResult",
           "state_names", "run_montecarlo", "reproduce_alarm", "region_from_certificate",
           "regions_from_directory", "place_initial_states", "relative_state"]


class RegionFileError(InputError):
    """A certificate/region file is unreadable or malformed."""


@runtime_checkable
class Region(Protocol):
    """A set of initial relative states; ``x`` has shape (..., dim) in the order of ``names``."""

    names: tuple[str, ...]
    certified: bool

    def contains(self, x: np.ndarray) -> np.ndarray: ...

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray: ...

    def volume(self) -> float: ...

    def bounding_box(self) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class BoxRegion:
    """The axis-aligned box ``lower <= x <= upper`` (angles in radians)."""

    names: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    certified: bool = False
    source: str = "default box"

    def contains(self, x):
        x = np.asarray(x, dtype=float)
        return np.all((x >= np.asarray(self.lower)) & (x <= np.asarray(self.upper)), axis=-1)

    def sample(self, rng, n):
        lo, hi = np.asarray(self.lower), np.asarray(self.upper)
        return lo + (hi - lo) * rng.random((n, len(lo)))

    def volume(self):
        return float(np.prod(np.asarray(self.upper) - np.asarray(self.lower)))

    def bounding_box(self):
        return np.asarray(self.lower, dtype=float), np.asarray(self.upper, dtype=float)

    def scaled(self, factor: float, floor: Sequence[float] | None = None,
               ceiling: Sequence[float] | None = None) -> BoxRegion:
        """The box ``factor`` times as wide about the same centre, clipped to ``[floor, ceiling]``."""
        lo, hi = self.bounding_box()
        mid, half = (lo + hi) / 2, (hi - lo) / 2 * factor
        new_lo, new_hi = mid - half, mid + half
        if floor is not None:
            new_lo = np.maximum(new_lo, floor)
        if ceiling is not None:
            new_hi = np.minimum(new_hi, ceiling)
        return BoxRegion(self.names, tuple(new_lo), tuple(new_hi), False, f"{factor:g} x {self.source}")


@dataclass(frozen=True)
class SublevelRegion:
    """``{x in box : V(x) <= level}`` for a vectorised ``V`` (e.g. a certified Lyapunov function).

    Sampling is by rejection from the bounding box; the volume is estimated once by Monte Carlo
    (``volume_samples`` points from a fixed stream, so it is reproducible).
    """

    names: tuple[str, ...]
    V: Callable[[np.ndarray], np.ndarray]
    level: float
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    certified: bool = True
    source: str = "certificate"
    volume_samples: int = 200_000

    def contains(self, x):
        x = np.asarray(x, dtype=float)
        inside_box = np.all((x >= np.asarray(self.lower)) & (x <= np.asarray(self.upper)), axis=-1)
        with np.errstate(all="ignore"):
            return inside_box & (np.asarray(self.V(x)) <= self.level)

    def sample(self, rng, n):
        box = BoxRegion(self.names, self.lower, self.upper)
        out = np.empty((0, len(self.lower)))
        for _ in range(1000):
            cand = box.sample(rng, max(2 * (n - len(out)), 64))
            out = np.concatenate([out, cand[self.contains(cand)]])
            if len(out) >= n:
                return out[:n]
        raise RegionFileError(f"{self.source}: the sublevel set is (nearly) empty inside its bounding box")

    def volume(self):
        box = BoxRegion(self.names, self.lower, self.upper)
        pts = box.sample(np.random.default_rng(0), self.volume_samples)
        return box.volume() * float(np.mean(self.contains(pts)))

    def bounding_box(self):
        return np.asarray(self.lower, dtype=float), np.asarray(self.upper, dtype=float)


def state_names(controller) -> tuple[str, ...]:
    """Names of the relative-state coordinates sampled for ``controller``."""
    if isinstance(controller, SBC):
        return ("l", "psi", "e_theta")
    if isinstance(controller, SSC):
        return (f"l_{controller.leaders[0]}", f"l_{controller.leaders[1]}", "e_theta")
    raise InputError(f"controller '{controller.name}' ({controller.kind}) has no Monte Carlo region (SBC/SSC only)")


def equilibrium_heading_range(formation: Formation, controller, duration: float = 20.0) -> tuple[float, float]:
    """Range of ``e_theta`` along the ideal closed loop started at the goal (second half of ``duration``).

    The orientation error is the internal dynamics (14); it settles at zero only on straight lines
    (on the circle of Fig. 8 it settles near 30 deg), so a box about the goal must be centred there.
    """
    goal = np.array([[controller.l_d, controller.psi_d, 0.0]]) if isinstance(controller, SBC) else \
        np.array([[controller.l_d[0], controller.l_d[1], 0.0]])
    poses0, _ = place_initial_states(formation, controller, goal)
    names = [r.name for r in formation.robots]
    d = formation.robot(controller.robot).d
    e_seen: list[float] = []
    half = int(round(duration * formation.sensors.rate / 2))

    def observer(k, t, poses, est, active, v, w):
        if k >= half:
            e_seen.append(float(relative_state(controller, poses, names, d)[0, 2]))

    opts = SimulationOptions(ekf=False, duration=duration, record=False,
                             fixed_controllers=_fixed_assignment(formation, controller))
    quiet = dataclasses.replace(formation, sensors=dataclasses.replace(formation.sensors, range_noise=0.0,
                                                                       bearing_noise=0.0, dropout=0.0))
    simulate(quiet, opts, poses0=poses0, observer=observer)
    return min(e_seen), max(e_seen)


def default_region(formation: Formation, controller, half_l: float = 0.25,
                   half_angle: float = math.radians(30)) -> BoxRegion:
    """A box about the controller's goal: ``l^d +- half_l``, ``psi^d +- half_angle`` and ``e_theta``
    within ``half_angle`` of its range along the ideal closed loop at the goal
    (:func:`equilibrium_heading_range`)."""
    names = state_names(controller)
    e_lo, e_hi = equilibrium_heading_range(formation, controller)
    if isinstance(controller, SBC):
        lo = (max(controller.l_d - half_l, 0.05), controller.psi_d - half_angle, e_lo - half_angle)
        hi = (controller.l_d + half_l, controller.psi_d + half_angle, e_hi + half_angle)
    else:
        lo = (max(controller.l_d[0] - half_l, 0.05), max(controller.l_d[1] - half_l, 0.05), e_lo - half_angle)
        hi = (controller.l_d[0] + half_l, controller.l_d[1] + half_l, e_hi + half_angle)
    return BoxRegion(names, lo, hi, False, "default box")


def _polynomial(monomials, coefficients):
    exps = np.asarray(monomials, dtype=int)
    coef = np.asarray(coefficients, dtype=float)

    def V(x):
        x = np.asarray(x, dtype=float)
        return np.sum(coef * np.prod(x[..., None, :] ** exps, axis=-1), axis=-1)

    return V


def load_region(path: str | Path) -> tuple[str, Region]:
    """Read a region file; returns ``(controller name, region)``.

    Format (JSON; angles in radians)::

        {"controller": "SB12", "variables": ["l", "psi", "e_theta"], "certified": true,
         "region": {"type": "box", "lower": [...], "upper": [...]}}
        {"controller": "SB12", "variables": [...],
         "region": {"type": "sublevel", "level": 0.1, "lower": [...], "upper": [...],
                    "polynomial": {"monomials": [[2, 0, 0], ...], "coefficients": [1.0, ...]}}}

    A sublevel polynomial is in the listed variables themselves (shift them in the coefficients).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        name = str(data["controller"])
        variables = tuple(str(v) for v in data["variables"])
        spec = data["region"]
        lower = tuple(float(v) for v in spec["lower"])
        upper = tuple(float(v) for v in spec["upper"])
        certified = bool(data.get("certified", True))
        if not (len(lower) == len(upper) == len(variables)) or any(a >= b for a, b in zip(lower, upper, strict=True)):
            raise ValueError("lower/upper must have one entry per variable with lower < upper")
        if spec["type"] == "box":
            return name, BoxRegion(variables, lower, upper, certified, str(path))
        if spec["type"] == "sublevel":
            poly = spec["polynomial"]
            if any(len(m) != len(variables) for m in poly["monomials"]):
                raise ValueError("every monomial needs one exponent per variable")
            V = _polynomial(poly["monomials"], poly["coefficients"])
            return name, SublevelRegion(variables, V, float(spec["level"]), lower, upper, certified, str(path))
        raise ValueError(f"unknown region type {spec['type']!r}")
    except FileNotFoundError:
        raise RegionFileError(f"{path}: file not found") from None
    except (OSError, ValueError, KeyError, TypeError) as exc:
        reason = f"missing key {exc}" if isinstance(exc, KeyError) else str(exc)
        raise RegionFileError(f"{path}: invalid region file: {' '.join(reason.split())}") from None


def _coordinates(formation: Formation, controller) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
    """Names a certificate's states may use, as functions of the sampled relative state ``x (..., 3)``.

    SBC: ``l``, ``psi``, ``e_theta`` and the errors ``e_l = l^d - l``, ``e_psi = wrap(psi^d - psi)``
    (the paper's ``e1, e2, e3`` for ``SB_13C``). SSC: ``l_<leader>``, ``e_theta``, ``e_l1``, ``e_l2``
    (the paper's ``e1, e4, e3`` for ``S_13S_23C``).
    """
    if isinstance(controller, SBC):
        l_d, psi_d = controller.l_d, controller.psi_d
        coords = {"l": lambda x: x[..., 0], "psi": lambda x: x[..., 1], "e_theta": lambda x: x[..., 2],
                  "e_l": lambda x: l_d - x[..., 0], "e_psi": lambda x: wrap_angle(psi_d - x[..., 1])}
        coords.update(e1=coords["e_l"], e2=coords["e_psi"], e3=coords["e_theta"])
    else:
        a, b = controller.leaders
        la, lb = controller.l_d
        coords = {f"l_{a}": lambda x: x[..., 0], f"l_{b}": lambda x: x[..., 1], "e_theta": lambda x: x[..., 2],
                  "e_l1": lambda x: la - x[..., 0], "e_l2": lambda x: lb - x[..., 1]}
        coords.update(e1=coords["e_l1"], e4=coords["e_l2"], e3=coords["e_theta"])
    return coords


def region_from_certificate(path: str | Path, formation: Formation, controller,
                            state_map: dict[str, str] | None = None, pilot: int = 200_000) -> SublevelRegion:
    """The certified region ``{V <= level}`` of a ``formcert-certificate/1`` file (kind ``roa`` or
    ``invariant``) in ``controller``'s sampled coordinates.

    Each certificate state must be a name of :func:`_coordinates` (directly or via ``state_map``:
    certificate name -> coordinate name); states that recast an angle (``sin``/``cos`` of it) are
    evaluated from that angle. The sampling box is the bounding box of the set found by a pilot of
    ``pilot`` points in the physical domain, widened by 10 %. The certificate is *not* re-checked
    here: run ``verify check-certificate`` on it first.
    """
    from proofs.certificate import read_certificate
    from proofs.exceptions import CertificateFormatError

    path = Path(path)
    try:
        cert = read_certificate(path)
    except CertificateFormatError as exc:
        raise RegionFileError(" ".join(str(exc).split())) from None
    claim = cert.claim
    if claim.kind not in ("roa", "invariant"):
        raise RegionFileError(f"{path}: claim kind '{claim.kind}' does not define a region (need roa or invariant)")
    V, level = claim.data.V, float(claim.data.level)
    coords = _coordinates(formation, controller)
    recast = {a.sin_name: (np.sin, a.angle) for a in claim.system.angles}
    recast.update({a.cos_name: (np.cos, a.angle) for a in claim.system.angles})
    state_map = dict(state_map or {})
    fns = []
    for state in claim.system.states:
        if state in recast:
            fn, angle = recast[state]
            base = state_map.get(angle, angle)
            if base not in coords:
                raise RegionFileError(f"{path}: angle '{angle}' is not one of {sorted(coords)}")
            fns.append(lambda x, fn=fn, g=coords[base]: fn(g(x)))
            continue
        name = state_map.get(state, state)
        if name not in coords:
            raise RegionFileError(f"{path}: state '{state}' is not one of {sorted(coords)} (map it with state_map)")
        fns.append(coords[name])
    variables = V.variables

    def V_num(x):
        values = {s: fn(x) for s, fn in zip(claim.system.states, fns, strict=True)}
        return V.evaluate_generic([values.get(v, 0.0) for v in variables], convert=float)

    names = state_names(controller)
    r2 = formation.sensors.r2
    if isinstance(controller, SBC):
        lo = np.array([0.05, controller.psi_d - math.pi, -math.pi])
        hi = np.array([r2, controller.psi_d + math.pi, math.pi])
    else:
        lo, hi = np.array([0.05, 0.05, -math.pi]), np.array([r2, r2, math.pi])
    rng = np.random.default_rng(0)
    pts = lo + (hi - lo) * rng.random((pilot, 3))
    values = np.asarray(V_num(pts))
    centre = pts[int(np.argmin(values))]
    inside = pts[values <= level]
    # a small set needs a finer pilot: shrink the pilot box about the point of least V until it holds
    # enough points, and accept it only if the set does not touch the shrunken box's walls
    for scale in (0.5, 0.25, 0.1, 0.05, 0.02, 0.01):
        if len(inside) >= 200:
            break
        half = (hi - lo) / 2 * scale
        b_lo, b_hi = np.maximum(centre - half, lo), np.minimum(centre + half, hi)
        cand = b_lo + (b_hi - b_lo) * rng.random((pilot, 3))
        cand_in = cand[np.asarray(V_num(cand)) <= level]
        if len(cand_in) >= 200:
            wall = 0.01 * (b_hi - b_lo)
            touches = ((cand_in.min(axis=0) < b_lo + wall) & (b_lo > lo)) | \
                ((cand_in.max(axis=0) > b_hi - wall) & (b_hi < hi))
            if touches.any():
                raise RegionFileError(f"{path}: {{V <= {level:g}}} is too thin to sample in the physical domain")
            inside = cand_in
    if len(inside) < 10:
        raise RegionFileError(f"{path}: {{V <= {level:g}}} is (nearly) empty in the physical domain")
    span = inside.max(axis=0) - inside.min(axis=0)
    box_lo = np.maximum(inside.min(axis=0) - 0.05 * span, lo)
    box_hi = np.minimum(inside.max(axis=0) + 0.05 * span, hi)
    return SublevelRegion(names, V_num, level, tuple(box_lo), tuple(box_hi), True, str(path))


def regions_from_directory(directory: str | Path, formation: Formation) -> dict[str, Region]:
    """``<controller>.json`` files of a directory: formcert certificates or simple region files."""
    out: dict[str, Region] = {}
    for path in sorted(Path(directory).glob("*.json")):
        try:
            head = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise RegionFileError(f"{path}: not readable JSON: {exc}") from None
        if isinstance(head, dict) and str(head.get("format", "")).startswith("formcert-certificate/"):
            name = path.stem
            try:
                controller = formation.controller(name)
            except KeyError:
                raise RegionFileError(f"{path}: no controller '{name}' in {formation.name}") from None
            out[name] = region_from_certificate(path, formation, controller)
        else:
            name, region = load_region(path)
            out[name] = region
    return out


@dataclass(frozen=True)
class MonteCarloOptions:
    """How to run the campaign; results record all of it.

    ``n_runs`` initial states per controller (half inside the region, half in the outer box
    ``outer_factor`` times as wide), each simulated with the true state and with the EKF.
    """

    n_runs: int = 1000
    seed: int = 0
    duration: float = 20.0
    chunk_size: int = 20_000
    outer_factor: float = 2.0
    tol_l: float = 0.05
    tol_psi: float = math.radians(5.0)
    settle_window: float = 1.0  # goal/estimate errors are averaged over the last seconds
    ekf_tol_v: float = 0.1
    ekf_tol_w: float = 0.15
    ekf_tol_heading: float = math.radians(10.0)
    max_alarms: int = 100
    plot_samples: int = 5000
    controllers: tuple[str, ...] = ()  # empty: every SBC and SSC
    progress: bool = True
    supervisor: SupervisorOptions = field(default_factory=SupervisorOptions)
    ekf_options: EKFOptions = field(default_factory=EKFOptions)


@dataclass(frozen=True)
class ControllerReport:
    """Monte Carlo statistics of one controller (``ideal`` and ``ekf`` dicts of the same keys)."""

    controller: str
    kind: str
    variables: tuple[str, ...]
    region_source: str
    certified: bool
    region_volume: float
    outer_volume: float
    runs: int
    invalid: int  # samples without a geometric realisation (SSC triangle inequality)
    ideal: dict
    ekf: dict
    empirical_volume: float  # outer volume x fraction of valid outer samples reaching the goal (ideal)
    volume_ratio: float  # empirical / region volume
    alarms: tuple[dict, ...]
    alarm_count: int
    ekf_errors: dict
    # up to MonteCarloOptions.plot_samples runs for plots (arrays; left out of the JSON)
    scatter: dict = field(default_factory=dict, repr=False, compare=False)


@dataclass(frozen=True)
class MonteCarloResult:
    formation: str
    seed: int
    options: dict
    reports: tuple[ControllerReport, ...]
    versions: dict

    @property
    def alarm_count(self) -> int:
        return sum(r.alarm_count for r in self.reports)

    def to_json(self) -> dict:
        return {"formation": self.formation, "seed": self.seed, "options": self.options, "versions": self.versions,
                "alarm_count": self.alarm_count,
                "controllers": [{k: v for k, v in vars(r).items() if k != "scatter"} for r in self.reports]}


def _shape_poses(formation: Formation) -> np.ndarray:
    """Poses with every robot at its desired place (desired mode, straight-line steady state)."""
    ref = formation.robot(formation.reference.robot)
    shape = formation.desired_shape()
    c, s = math.cos(ref.theta), math.sin(ref.theta)
    poses = []
    for r in formation.robots:
        if r.name in shape:
            x, y = shape[r.name]
            poses.append([ref.x + c * x - s * y, ref.y + s * x + c * y, ref.theta])
        else:
            poses.append([r.x, r.y, r.theta])
    return np.array(poses)


def place_initial_states(formation: Formation, controller, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Initial poses (n, R, 3) realising relative states (n, 3) of ``controller``'s robot.

    Returns ``(poses, valid)``; ``valid`` is False where an SSC state violates the triangle inequality.
    """
    base = _shape_poses(formation)
    names = [r.name for r in formation.robots]
    j = names.index(controller.robot)
    d = formation.robot(controller.robot).d
    n = len(states)
    poses = np.repeat(base[None], n, axis=0)
    valid = np.ones(n, dtype=bool)
    if isinstance(controller, SBC):
        i = names.index(controller.leader)
        leader = base[i]
        l, psi, e = states[:, 0], states[:, 1], states[:, 2]
        th_j = leader[2] - e
        px = leader[0] + l * np.cos(leader[2] + psi)
        py = leader[1] + l * np.sin(leader[2] + psi)
    else:
        i1, i2 = (names.index(n_) for n_ in controller.leaders)
        th_j = base[i1, 2] - states[:, 2]
        px = np.empty(n)
        py = np.empty(n)
        for k in range(n):  # placement only (once per run, not per step)
            p = ssc_point(tuple(base[i1, :2]), tuple(base[i2, :2]), (states[k, 0], states[k, 1]), controller.side)
            if p is None:
                valid[k] = False
                p = (base[j, 0] + d, base[j, 1])
            px[k], py[k] = p
    poses[:, j, 0] = px - d * np.cos(th_j)
    poses[:, j, 1] = py - d * np.sin(th_j)
    poses[:, j, 2] = th_j
    return poses, valid


def relative_state(controller, poses: np.ndarray, names: Sequence[str], d: float) -> np.ndarray:
    """The sampled coordinates of ``controller``'s robot from poses (..., R, 3), shape (..., 3)."""
    j = names.index(controller.robot)
    if isinstance(controller, SBC):
        i = names.index(controller.leader)
        l, psi, _, e = relative_geometry(poses[..., i, :], poses[..., j, :], d)
        return np.stack([l, psi, e], axis=-1)
    i1, i2 = (names.index(n_) for n_ in controller.leaders)
    l1, _, _, e = relative_geometry(poses[..., i1, :], poses[..., j, :], d)
    l2, _, _, _ = relative_geometry(poses[..., i2, :], poses[..., j, :], d)
    return np.stack([l1, l2, e], axis=-1)


def _unwrap_near(x: np.ndarray, region_center: np.ndarray, angular: Sequence[bool]) -> np.ndarray:
    """Put angular coordinates on the branch nearest the region's centre (psi^d = 180 deg vs -180)."""
    x = x.copy()
    for k, is_angle in enumerate(angular):
        if is_angle:
            x[..., k] = region_center[k] + wrap_angle(x[..., k] - region_center[k])
    return x


class _Progress:
    def __init__(self, total: int, enabled: bool, stream=None):
        self.total, self.done, self.enabled = max(total, 1), 0, enabled
        self.stream = stream or sys.stderr
        self.label = ""

    def show(self, partial: float = 0.0):
        if not self.enabled:
            return
        frac = min((self.done + partial) / self.total, 1.0)
        bar = "#" * int(30 * frac)
        self.stream.write(f"\r[{bar:<30}] {100 * frac:5.1f}% {self.label:<40}")
        self.stream.flush()

    def advance(self, n: int):
        self.done += n
        self.show()

    def close(self):
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def _chunk_rng(seed: int, controller_index: int, chunk: int) -> np.random.Generator:
    """The stream of one chunk of one controller: ``SeedSequence(seed, spawn_key=(controller, chunk))``."""
    seq = np.random.SeedSequence(seed, spawn_key=(controller_index, chunk))
    return np.random.Generator(np.random.PCG64(seq))


def _simulate_chunk(formation, controller, poses0, region, goal, opts: MonteCarloOptions, ekf: bool,
                    sim_seed: int, progress: _Progress, weight: int):
    """Simulate one chunk; returns per-run stayed, reached, final relative state and EKF errors."""
    names = [r.name for r in formation.robots]
    d = formation.robot(controller.robot).d
    n = len(poses0)
    lo, hi = region.bounding_box()
    center = (lo + hi) / 2
    angular = [nm in ("psi", "e_theta") for nm in region.names]
    stayed = np.ones(n, dtype=bool)
    rate = formation.sensors.rate
    n_steps = int(round(opts.duration * rate))
    window_start = n_steps - max(int(round(opts.settle_window * rate)), 1)
    acc_state = np.zeros((n, 3))
    acc_err = np.zeros((n, 3))  # |v|, |w|, |heading| errors of the controller's first pair
    count = [0]
    leaders = controller.leaders
    first_leader = names.index(leaders[0])
    j = names.index(controller.robot)
    pair_index: list[int] = []

    def observer(k, t, poses, est, active, v, w):
        x = _unwrap_near(relative_state(controller, poses, names, d), center, angular)
        stayed[:] &= region.contains(x)
        if k >= window_start:
            acc_state[:] += x
            count[0] += 1
            if est is not None:
                p = pair_index[0]
                th = poses[:, first_leader, 2] - poses[:, j, 2]
                acc_err[:, 0] += np.abs(est[:, p, 3] - v[:, first_leader])
                acc_err[:, 1] += np.abs(est[:, p, 4] - w[:, first_leader])
                acc_err[:, 2] += np.abs(wrap_angle(est[:, p, 2] - th))
        if k % max(n_steps // 20, 1) == 0:
            progress.show(weight * k / n_steps)

    # which EKF pair is (first leader -> robot): the simulator's pair order is palette-driven
    from .batch import _Plan

    plan = _Plan(formation, {controller.robot: controller.name})
    pair_index.append(plan.pair_index[(first_leader, j)])
    sim_opts = SimulationOptions(n_copies=n, seed=sim_seed, ekf=ekf, duration=opts.duration, record=False,
                                 fixed_controllers=_fixed_assignment(formation, controller),
                                 supervisor=opts.supervisor, ekf_options=opts.ekf_options)
    res = simulate(formation, sim_opts, poses0=poses0, observer=observer)
    final = acc_state / max(count[0], 1)
    reached = goal(final) & ~res.nonfinite
    errors = acc_err / max(count[0], 1)
    return stayed & ~res.nonfinite, reached, final, errors, res.nonfinite


def _fixed_assignment(formation: Formation, controller) -> tuple[tuple[str, str], ...]:
    desired = formation.mode(formation.desired_mode)
    out = []
    for robot, cname in desired.assignment:
        out.append((robot, controller.name if robot == controller.robot else cname))
    return tuple(out)


def _goal(controller, opts: MonteCarloOptions):
    if isinstance(controller, SBC):
        def goal(x):
            return (np.abs(x[:, 0] - controller.l_d) < opts.tol_l) & \
                (np.abs(wrap_angle(x[:, 1] - controller.psi_d)) < opts.tol_psi)
    else:
        def goal(x):
            return (np.abs(x[:, 0] - controller.l_d[0]) < opts.tol_l) & \
                (np.abs(x[:, 1] - controller.l_d[1]) < opts.tol_l)
    return goal


def _rates(inside, valid, stayed, reached) -> dict:
    def frac(mask, ok):
        m = mask & valid
        return float(np.mean(ok[m])) if m.any() else None

    return {
        "inside_runs": int((inside & valid).sum()), "outer_runs": int((~inside & valid).sum()),
        "inside_stayed_and_reached": frac(inside, stayed & reached),
        "inside_reached": frac(inside, reached),
        "inside_stayed": frac(inside, stayed),
        "outer_reached": frac(~inside, reached),
    }


def reproduce_alarm(formation: Formation, alarm: dict, duration: float = 20.0):
    """Re-simulate one alarm's run (true state, recorded) from its initial state.

    Ideal runs of a fixed controller do not depend on the random stream (noise only enters the
    guards, which a fixed controller ignores), so this reproduces the campaign's run exactly.
    """
    ctrl = formation.controller(alarm["controller"])
    state = np.array([[alarm["initial_state"][n] for n in state_names(ctrl)]])
    poses0, _ = place_initial_states(formation, ctrl, state)
    opts = SimulationOptions(ekf=False, duration=duration, fixed_controllers=_fixed_assignment(formation, ctrl),
                             seed=alarm.get("seed"))
    return simulate(formation, opts, poses0=poses0)


def run_montecarlo(formation: Formation, options: MonteCarloOptions | None = None,
                   regions: dict[str, Region] | None = None) -> MonteCarloResult:
    """Run the campaign for every selected controller (see the module docstring)."""
    opts = options or MonteCarloOptions()
    regions = dict(regions or {})
    selected = [c for c in formation.controllers if isinstance(c, SBC | SSC)]
    if opts.controllers:
        known = {c.name for c in selected}
        for name in opts.controllers:
            if name not in known:
                raise InputError(f"controller '{name}': not an SBC/SSC controller of {formation.name}")
        selected = [c for c in selected if c.name in opts.controllers]
    for name, region in regions.items():
        ctrl = next((c for c in selected if c.name == name), None)
        if ctrl is not None and tuple(region.names) != state_names(ctrl):
            raise InputError(f"region of '{name}' has variables {list(region.names)}, expected "
                             f"{list(state_names(ctrl))}")
    n_chunks_per = max(1, math.ceil(opts.n_runs / opts.chunk_size))
    progress = _Progress(2 * opts.n_runs * len(selected), opts.progress)
    reports = []
    for c_index, ctrl in enumerate(selected):
        region = regions.get(ctrl.name) or default_region(formation, ctrl)
        lo, hi = region.bounding_box()
        floor = [0.05, -np.inf, -math.pi] if isinstance(ctrl, SBC) else [0.05, 0.05, -math.pi]
        ceiling = [formation.sensors.r2, np.inf, math.pi]
        outer = BoxRegion(region.names, tuple(lo), tuple(hi)).scaled(opts.outer_factor, floor, ceiling)
        goal = _goal(ctrl, opts)
        acc = {k: [] for k in ("states", "inside", "valid", "stayed_i", "reached_i", "stayed_e", "reached_e", "err_e",
                               "nonfinite", "from_outer")}
        alarms: list[dict] = []
        alarm_count = 0
        for chunk in range(n_chunks_per):
            start = chunk * opts.chunk_size
            size = min(opts.chunk_size, opts.n_runs - start)
            # a stream per (controller, chunk): independent, and reproducible from the pair alone
            rng = _chunk_rng(opts.seed, c_index, chunk)
            n_in = size // 2
            states = np.concatenate([region.sample(rng, n_in), outer.sample(rng, size - n_in)])
            inside = region.contains(states)
            poses0, valid = place_initial_states(formation, ctrl, states)
            sim_seed = int(rng.integers(2 ** 62))
            progress.label = f"{ctrl.name} chunk {chunk + 1}/{n_chunks_per} ideal"
            st_i, re_i, _, _, nf_i = _simulate_chunk(formation, ctrl, poses0, region, goal, opts, False, sim_seed,
                                                    progress, size)
            progress.advance(size)
            progress.label = f"{ctrl.name} chunk {chunk + 1}/{n_chunks_per} EKF"
            st_e, re_e, _, err_e, nf_e = _simulate_chunk(formation, ctrl, poses0, region, goal, opts, True,
                                                         sim_seed, progress, size)
            progress.advance(size)
            for key, val in (("states", states), ("inside", inside), ("valid", valid), ("stayed_i", st_i),
                             ("reached_i", re_i),
                             ("stayed_e", st_e), ("reached_e", re_e), ("err_e", err_e), ("nonfinite", nf_i | nf_e),
                             ("from_outer", np.arange(size) >= n_in)):
                acc[key].append(val)
            if region.certified:
                bad = inside & valid & ~(st_i & re_i)
                alarm_count += int(bad.sum())
                for k in np.flatnonzero(bad)[: max(opts.max_alarms - len(alarms), 0)]:
                    alarms.append({"controller": ctrl.name, "controller_index": c_index, "seed": opts.seed,
                                   "chunk": chunk,
                                   "index_in_chunk": int(k), "run": start + int(k),
                                   "initial_state": dict(zip(region.names, map(float, states[k]), strict=True)),
                                   "left_region": bool(not st_i[k]), "missed_goal": bool(not re_i[k])})
        cat = {k: np.concatenate(v) for k, v in acc.items()}
        inside, valid = cat["inside"], cat["valid"]
        ideal = _rates(inside, valid, cat["stayed_i"], cat["reached_i"])
        ekf = _rates(inside, valid, cat["stayed_e"], cat["reached_e"])
        err = cat["err_e"][valid & cat["reached_e"]] if (valid & cat["reached_e"]).any() else cat["err_e"][valid]
        ok_est = (cat["err_e"][:, 0] < opts.ekf_tol_v) & (cat["err_e"][:, 1] < opts.ekf_tol_w) & \
            (cat["err_e"][:, 2] < opts.ekf_tol_heading) & ~cat["nonfinite"]
        ekf["ekf_success_rate"] = float(np.mean(ok_est[valid])) if valid.any() else None
        ekf_errors = {}
        for k, key in enumerate(("abs_v_error", "abs_w_error", "abs_heading_error_deg")):
            col = err[:, k] * (180 / math.pi if k == 2 else 1.0)
            ekf_errors[key] = {"mean": float(np.mean(col)), "median": float(np.median(col)),
                               "p95": float(np.percentile(col, 95)), "max": float(np.max(col))} if len(col) else {}
        # the outer-box half of the samples is uniform in the outer box, so the empirical basin inside it
        # has volume vol(outer) * P(reach | uniform in outer box); unrealisable states count as misses
        from_outer = cat["from_outer"]
        frac_outer = float(np.mean((cat["reached_i"] & valid)[from_outer])) if from_outer.any() else 0.0
        empirical = outer.volume() * frac_outer
        rvol = region.volume()
        reports.append(ControllerReport(
            controller=ctrl.name, kind=ctrl.kind, variables=tuple(region.names), region_source=region.source,
            certified=region.certified, region_volume=rvol, outer_volume=outer.volume(), runs=opts.n_runs,
            invalid=int((~valid).sum()), ideal=ideal, ekf=ekf, empirical_volume=empirical,
            volume_ratio=empirical / rvol if rvol > 0 else math.inf, alarms=tuple(alarms), alarm_count=alarm_count,
            ekf_errors=ekf_errors,
            scatter={k: cat[k][: opts.plot_samples] for k in ("states", "inside", "valid", "reached_i", "stayed_i",
                                                               "reached_e", "stayed_e", "err_e")}
            | {"box": region.bounding_box()}))
    progress.close()
    opts_json = {k: v for k, v in vars(opts).items() if k not in {"supervisor", "ekf_options"}}
    opts_json["controllers"] = list(opts.controllers)
    return MonteCarloResult(formation.name, opts.seed, opts_json, tuple(reports), versions())
