"""The base of every file-format model and its bounded number types, shared by shapes and scenarios."""

from __future__ import annotations

from contextvars import ContextVar
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from ..limits import COORD_MAX_M

# Folder that relative file names (meshes, heightmaps) resolve against while a scenario is validated.
# A context variable rather than pydantic's validation context, because Scenario's own __init__ (which
# pydantic also calls from model_validate) cannot forward that context.
BASE_DIR: ContextVar[str] = ContextVar("skyroute_base_dir", default=".")
# Every coordinate and length is bounded by limits.COORD_MAX_M, so that sums, squares and products of a
# few of them stay finite in float64 (bounds of 1e308 would overflow the first extent computed).
FiniteFloat = Annotated[float, Field(allow_inf_nan=False, ge=-COORD_MAX_M, le=COORD_MAX_M)]
PositiveFloat = Annotated[float, Field(gt=0, le=COORD_MAX_M, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, le=COORD_MAX_M, allow_inf_nan=False)]


class FrozenModel(BaseModel):
    """Base of every file-format model: immutable, unknown keys rejected, compared by fields."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    def __eq__(self, other: object) -> bool:
        # Equal when of the same type with equal fields. Private attributes hold data derived from the
        # fields (a mesh or heightmap read from its file, caches) and numpy arrays, which would make
        # pydantic's default comparison fail or raise.
        if type(self) is not type(other):
            return NotImplemented
        return all(getattr(self, k) == getattr(other, k) for k in type(self).model_fields)
