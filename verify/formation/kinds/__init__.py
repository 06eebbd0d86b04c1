"""Controller kinds as verify certifies them: one module per kind, one registration line each.

:data:`CERTIFIERS` maps ``ctrl.kind`` to the kind's :class:`KindCertifier`: its certification pipeline
(:meth:`KindCertifier.certify`, built from :mod:`verify.formation.kit`) and the facets the rest of verify
asks of a kind (its pose enclosure, its symbolic pose and domain constraints for prepares and transitions,
its set points, its theorem constant, its one-line description, its role in the switched analysis of
Section 3.2, :class:`LeaderFollowingLaw`, optional). Adding a kind: a module here with a
:class:`KindCertifier` subclass and ``CERTIFIER``, and its line below.
"""

from __future__ import annotations

from . import navigation, sbc, sdoc, ssc
from .base import BearingSetPoint, CertifyContext, KindCertifier, LeaderFollowingLaw, UnknownKindError
from .registry import CERTIFIERS, certifier_of

__all__ = ["CERTIFIERS", "certifier_of", "KindCertifier", "CertifyContext", "UnknownKindError",
           "LeaderFollowingLaw", "BearingSetPoint"]

CERTIFIERS.update({
    sbc.CERTIFIER.kind: sbc.CERTIFIER,
    ssc.CERTIFIER.kind: ssc.CERTIFIER,
    sdoc.CERTIFIER.kind: sdoc.CERTIFIER,
    navigation.CERTIFIER.kind: navigation.CERTIFIER,
})
