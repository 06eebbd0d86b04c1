"""The simulator's facet of every controller kind, keyed by the kind's name (``ctrl.kind``).

``SIM_KINDS[ctrl.kind]`` is the :class:`~sim.kinds.base.SimKind` that knows how to run, measure and sample
a controller of that kind (see :mod:`sim.kinds.base`). Adding a kind to the simulator is one module here and
its line in :data:`SIM_KINDS` (plus, for the compiled loop, its branch in :func:`sim.kernels.sample_step`).
"""

from __future__ import annotations

from .base import ControlContext, KernelTables, SimKind
from .navigation import NavigationSim
from .sbc import SbcSim
from .sdoc import SdocSim
from .ssc import SscSim

__all__ = ["SIM_KINDS", "SimKind", "ControlContext", "KernelTables", "sim_kind", "sampled_kinds"]

#: kind name -> its simulator facet
SIM_KINDS: dict[str, SimKind] = {k.name: k for k in (SbcSim(), SscSim(), SdocSim(), NavigationSim())}


def sim_kind(ctrl) -> SimKind:
    """The simulator facet of ``ctrl``'s kind.

    Raises
    ------
    KeyError
        If no facet is registered for ``ctrl.kind``.
    """
    return SIM_KINDS[ctrl.kind]


def sampled_kinds() -> tuple[str, ...]:
    """Names of the kinds with a Monte Carlo region, in registry order (``("SBC", "SSC")``)."""
    return tuple(name for name, kind in SIM_KINDS.items() if kind.samples)
