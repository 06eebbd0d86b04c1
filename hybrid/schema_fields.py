"""Field types of the config schema, shared by :mod:`hybrid.schema` and the controller kinds' spec models.

Every controller kind (:mod:`hybrid.kinds`) declares the pydantic model of its config entry with these
types, so that :mod:`hybrid.schema` can assemble the ``controllers`` union from the registered kinds.
Units: lengths in metres, times in seconds, **angles in degrees** (see :mod:`hybrid.schema`).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, StrictStr

__all__ = ["Number", "Positive", "NonNegative", "Name", "ExprText", "ANGLE_TEXT_PATTERN", "AngleText", "Angle",
           "doc_field", "StrictModel"]

Number = float  # strict mode: int or float, never bool or str; NaN and inf are refused
Positive = Annotated[Number, Field(gt=0)]
NonNegative = Annotated[Number, Field(ge=0)]
Name = Annotated[StrictStr, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$", max_length=40)]
ExprText = StrictStr | float
#: an angle with an explicit unit: ``"120 deg"``, ``"2.0944 rad"`` (a bare number is in degrees)
ANGLE_TEXT_PATTERN = r"^\s*[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?\s*(deg|rad)\s*$"
AngleText = Annotated[StrictStr, Field(pattern=ANGLE_TEXT_PATTERN)]
Angle = Number | AngleText


def doc_field(description: str, unit: str | None = None, **kw):
    """A field with its documentation (and unit) for the generated reference ``docs/config.md``.

    Parameters
    ----------
    description : str
        The key's meaning, one sentence.
    unit : str, optional
        Its unit (``"m"``, ``"deg"``, ``"1/s"``), stored in ``json_schema_extra``.
    **kw
        Passed on to :func:`pydantic.Field` (``default=...``).
    """
    extra = {"unit": unit} if unit else None
    return Field(description=description, json_schema_extra=extra, **kw)


class StrictModel(BaseModel):
    """Base of every schema model: unknown keys refused, no coercion, no NaN/inf, immutable."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)
