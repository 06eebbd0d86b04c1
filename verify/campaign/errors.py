"""The campaign engine's one exception for bad user input (flags, stores), apart from the model's.

The engine knows nothing of formations, so it does not use :class:`hybrid.errors.InputError`; the command
line treats both alike (one line on stderr, exit 2).
"""

from __future__ import annotations

__all__ = ["CampaignInputError"]


class CampaignInputError(ValueError):
    """A bad executor flag, an unreachable scheduler or a store of another campaign (never a bug)."""
