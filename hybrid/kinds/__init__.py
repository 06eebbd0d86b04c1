"""Controller kinds of the model layer: one module per kind, registered here (see :mod:`hybrid.kinds.base`).

Adding a kind: write ``hybrid/kinds/<kind>.py`` (its spec model, controller dataclass and a
:class:`~hybrid.kinds.base.ControllerKind`) and add its registration line below.
"""

from __future__ import annotations

from . import navigation, sbc, sdoc, ssc
from .base import (
    KINDS,
    BuildContext,
    ControllerKind,
    PaperClosedLoop,
    PaperOutputRate,
    StateNames,
    kind_of,
    of_kind,
    register,
    unregister,
)

__all__ = ["ControllerKind", "BuildContext", "StateNames", "PaperClosedLoop", "PaperOutputRate", "KINDS",
           "register", "unregister", "kind_of", "of_kind"]

# the registration order is the order of the config schema's union (docs, error messages)
register(sbc.KIND)
register(ssc.KIND)
register(sdoc.KIND)
register(navigation.KIND)
