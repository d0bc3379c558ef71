"""The one JSON encoding of results: arrays as lists, non-finite numbers as null, records as objects.

Every ``to_dict`` and every JSON file the library or the CLI writes goes through :func:`to_jsonable`
(it imports only numpy, so any layer may use it).
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import os
from pathlib import Path, PurePath
from typing import Any

import numpy as np


def to_jsonable(x: Any) -> Any:
    """JSON-ready data: dicts (string keys), lists, str, int, finite float, bool or None.

    numpy arrays and scalars become lists and Python numbers, NaN and +-inf (inside arrays too) None,
    dataclasses their fields, enums their values, paths strings. Objects with ``to_dict`` use it.
    """
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple | set | frozenset):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, np.generic):
        return to_jsonable(x.item())
    if isinstance(x, bool) or x is None:
        return x
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, enum.Enum):
        return to_jsonable(x.value)
    if isinstance(x, PurePath):
        return str(x)
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        to_dict = getattr(x, "to_dict", None)
        data = to_dict() if callable(to_dict) else {f.name: getattr(x, f.name) for f in dataclasses.fields(x)}
        return to_jsonable(data)
    return x


def dumps(data: Any, *, indent: int | None = 2) -> str:
    """``data`` as strict JSON text (no NaN literals)."""
    return json.dumps(to_jsonable(data), indent=indent, allow_nan=False)


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write ``data`` as strict JSON to ``path`` (parent folders created); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dumps(data) + "\n", encoding="utf-8")
    return path
