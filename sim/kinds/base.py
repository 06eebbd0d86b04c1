"""The simulator's facet of a controller kind: what :mod:`sim` needs to run, measure and sample a controller.

One :class:`SimKind` subclass per kind (``sim/kinds/<kind>.py``), registered in :data:`sim.kinds.SIM_KINDS`
under the kind's name (``ctrl.kind``: ``"SBC"``, ``"SSC"``, ``"SDoC"``, ``"AutonNavig"``). The rest of
:mod:`sim` asks the registry and never tests a controller's type:

* the batch control law of the numpy path (:meth:`SimKind.controls`, :mod:`sim.batch`);
* its row of the compiled loop's tables (:meth:`SimKind.kernel_row`, :mod:`sim.kernel_loop`; the
  compiled law itself is a branch of :func:`sim.kernels.sample_step` keyed by :attr:`SimKind.kernel_code`);
* its outputs and errors (:meth:`SimKind.outputs`, :meth:`SimKind.recovery_errors`, :mod:`sim.metrics`);
* the bearing set points plotted (:meth:`SimKind.bearing_set_points`, :mod:`sim.plots`);
* for kinds with a Monte Carlo region (:attr:`SimKind.samples`): the sampled relative-state coordinates,
  their goal, placement and boxes (:mod:`sim.montecarlo`, :mod:`sim.certificate_regions`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["SimKind", "ControlContext", "KernelTables", "PairQuantities"]

#: one EKF pair's quantities ``(l, psi, gamma, e, v_leader, w_leader)``, each (N,)
PairQuantities = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class ControlContext:
    """What a control law may read at one stage of the numpy path (:func:`sim.batch.simulate`).

    Attributes
    ----------
    formation : Formation
        The model (obstacles, palettes).
    index : dict of str to int
        Robot name -> robot index.
    palette_leaders : dict of str to list of int
        Per follower robot, the indices of every leader of its palette.
    poses : ndarray, shape (N, R, 3)
        True poses.
    estimated : bool
        The pair quantities are EKF estimates (else the true state).
    pair : callable
        ``pair(i, j)``: :data:`PairQuantities` of follower ``j`` behind leader ``i`` (cached per stage).
    damp : tuple of float
        ``(damp_below, damping)`` of the supervisor options (damped 2x2 solves near singularities).
    """

    formation: object
    index: dict
    palette_leaders: dict
    poses: np.ndarray
    estimated: bool
    pair: Callable[[int, int], PairQuantities]
    damp: tuple[float, float]


@dataclass(frozen=True)
class KernelTables:
    """The compiled loop's per-controller tables (:func:`sim.kernel_loop.build_program`), filled in place.

    Every array is indexed ``[f, c]`` (follower, palette entry); see :func:`sim.kernels.sample_step`.
    """

    kind: np.ndarray
    lead1: np.ndarray
    lead2: np.ndarray
    pair1: np.ndarray
    pair2: np.ndarray
    obstacle: np.ndarray
    slot_l: np.ndarray
    slot_det: np.ndarray
    par: np.ndarray
    nav_lead: np.ndarray
    nav_pair: np.ndarray


class SimKind:
    """Base class of a kind's simulator facet (stateless; one instance per kind in the registry).

    Attributes
    ----------
    name : str
        The kind's name (``ctrl.kind``).
    kernel_code : int
        The kind's code in the compiled loop (:mod:`sim.kernels`).
    samples : bool
        The kind has a Monte Carlo region (the methods after :meth:`bearing_set_points`).
    report_quantities : tuple of str
        The quantities whose vanishing makes the law singular, in the order :meth:`controls` reports them
        (``"l"``: a separation, checked against ``min_separation``; others against ``singular_threshold``).
    """

    name: str = ""
    kernel_code: int = -1
    samples: bool = False
    report_quantities: tuple[str, ...] = ()

    # -- simulation -------------------------------------------------------------------------------
    def controls(self, ctx: ControlContext, ctrl, j: int, d: float
                 ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
        """``(v, w, reports)`` of robot ``j`` under ``ctrl``: ``reports`` holds the values of
        :attr:`report_quantities`, in their order."""
        raise NotImplementedError

    def kernel_row(self, ctrl, tables: KernelTables, f: int, c: int, j: int, plan, slots: int) -> int:
        """Fill row ``[f, c]`` of the compiled loop's tables for ``ctrl`` (robot ``j``); returns the next
        free report slot (each of :attr:`report_quantities` has one: ``slot_l`` the first, ``slot_det`` the
        second)."""
        raise NotImplementedError

    # -- measurement ------------------------------------------------------------------------------
    def outputs(self, ctrl, formation, poses: np.ndarray, robot_index: Callable[[str], int], j: int,
                d: float) -> dict[str, np.ndarray]:
        """True outputs over time (``poses`` (S+1, N, R, 3)) and their desired values (``<output>_d``)."""
        return {}

    def recovery_errors(self, ctrl, outputs: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
        """``(|separation error|, |bearing error|)`` over time, for the recovery after a hold (None: no
        bearing output, not measured)."""
        return None

    def bearing_set_points(self, ctrl) -> tuple[float, ...]:
        """Desired bearings [rad] the plots centre their angle window on."""
        return ()

    # -- Monte Carlo (kinds with ``samples``) -------------------------------------------------------
    def state_names(self, ctrl) -> tuple[str, ...]:
        """Names of the sampled relative-state coordinates."""
        raise NotImplementedError

    def goal_state(self, ctrl) -> tuple[float, float, float]:
        """The relative state at the goal with zero heading error."""
        raise NotImplementedError

    def goal_box(self, ctrl, half: Sequence[float]) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Bounds about the goal: output half-width ``half[0]``, bearing half-width ``half[1]`` (kinds with a
        bearing) and orientation bound ``half[2]`` (``|e_theta| <= half[2]``), outputs floored at 0."""
        raise NotImplementedError

    def default_bounds(self, ctrl, e_range: tuple[float, float], half_l: float, half_angle: float
                       ) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """The default box about the goal: outputs ``+- half_l`` (floored at 0.05), bearing ``+- half_angle``,
        ``e_theta`` within ``half_angle`` of ``e_range``."""
        raise NotImplementedError

    def validity_bounds(self, ctrl, r2: float, d: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Every relative state the controller can run from: leaders seen (within ``r2``, beyond ``d``), any
        bearing and heading error."""
        raise NotImplementedError

    def outer_floor(self, ctrl) -> list[float]:
        """Lower bounds of a scaled outer box (separations stay positive)."""
        raise NotImplementedError

    def coordinates(self, ctrl) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
        """Names a certificate's states may use, as functions of the sampled state ``x (..., 3)``."""
        raise NotImplementedError

    def place(self, ctrl, poses: np.ndarray, states: np.ndarray, names: Sequence[str], j: int, d: float,
              valid: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(theta_j, px, py)``: heading and controlled point of robot ``j`` realising ``states`` (n, 3)
        given the others' ``poses`` (n, R, 3); clears ``valid`` where no realisation exists."""
        raise NotImplementedError

    def relative_state(self, ctrl, poses: np.ndarray, names: Sequence[str], j: int, d: float) -> np.ndarray:
        """The sampled coordinates from poses (..., R, 3), shape (..., 3)."""
        raise NotImplementedError

    def goal_test(self, ctrl, tol_l: float, tol_psi: float) -> Callable[[np.ndarray], np.ndarray]:
        """``goal(x)``: the outputs of states ``x`` (n, 3) are within the tolerances of their set points."""
        raise NotImplementedError
