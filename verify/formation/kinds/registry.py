"""The registry of controller-kind certifiers, :data:`CERTIFIERS` (filled by :mod:`verify.formation.kinds`).

It lives in a module of its own so that a kind's pipeline may place the robots of *other* kinds (its
leaders' pose enclosures) through the registry without importing the package that registers it.
"""

from __future__ import annotations

from .base import KindCertifier, UnknownKindError

__all__ = ["CERTIFIERS", "certifier_of"]

#: ``ctrl.kind`` -> its certifier; :mod:`verify.formation.kinds` registers one per kind module
CERTIFIERS: dict[str, KindCertifier] = {}


def certifier_of(kind) -> KindCertifier:
    """The certifier of a controller kind (its name ``ctrl.kind``, or the controller itself).

    Raises
    ------
    UnknownKindError
        When no certifier is registered for the kind: a new kind needs its module in
        :mod:`verify.formation.kinds` and its registration line there.
    """
    name = kind if isinstance(kind, str) else getattr(kind, "kind", None)
    try:
        return CERTIFIERS[name]
    except KeyError:
        raise UnknownKindError(f"no certifier is registered for controller kind {name!r} (registered: "
                               f"{', '.join(CERTIFIERS) or 'none'}); add its module to verify/formation/kinds/ "
                               f"and its registration line to verify/formation/kinds/__init__.py") from None
