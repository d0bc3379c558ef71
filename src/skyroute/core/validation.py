"""Turning pydantic's validation errors into one ``ScenarioError`` that names the user's field and the fix."""

from __future__ import annotations

import re
from typing import Any

from pydantic import ValidationError

from ..errors import ScenarioError
from ..limits import excerpt

# Advice appended to pydantic's terse messages, keyed by its error type.
_HINTS = {
    "missing": "add it",
    "extra_forbidden": "remove it or check its spelling",
    "greater_than": "give a larger value",
    "greater_than_equal": "give a larger value",
    "less_than_equal": "give a smaller value",
    "less_than": "give a smaller value",
    "finite_number": "give a finite number (no NaN or inf)",
    "float_parsing": "give a number",
    "float_type": "give a number",
    "too_short": "give the right number of coordinates",
    "too_long": "give the right number of coordinates",
}


def _field_path(loc: tuple, data: Any) -> str:
    """Dotted path like ``obstacles[2].radius`` from a pydantic location (tag names dropped)."""
    out = ""
    node = data
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
            node = node[part] if isinstance(node, list | tuple) and part < len(node) else None
            continue
        if isinstance(node, dict) and part not in node and isinstance(node.get("type"), str) and part == node["type"]:
            continue  # discriminated-union tag inserted by pydantic, not a user key
        out += f".{part}" if out else str(part)
        node = node.get(part) if isinstance(node, dict) else None
    return out


def scenario_error(exc: ValidationError, data: Any, source: str | None = None) -> ScenarioError:
    """The first problem of ``exc`` as a ScenarioError with a dotted field path (``obstacles[2].radius``)."""
    err = exc.errors()[0]
    inner = (err.get("ctx") or {}).get("error")
    field = _field_path(tuple(err["loc"]), data)
    if isinstance(inner, ScenarioError):
        return ScenarioError(_strip(str(inner), inner.field), field=_join(field, inner.field), source=source)
    msg = err["msg"]
    if err["type"] == "union_tag_invalid":
        msg = f"unknown shape type {excerpt(err['ctx'].get('tag'))}; expected one of {err['ctx'].get('expected_tags')}"
        field = _join(field, "type")  # the key to edit is the shape's `type`
    elif err["type"] == "union_tag_not_found":
        msg = "missing `type`; give one of circle, sphere, box, cylinder, cone, ellipsoid, prism, annulus, mesh"
        field = _join(field, "type")
    else:
        msg = re.sub(r"^Value error, ", "", msg)
        if "input" in err and err["type"] not in ("missing",):
            msg += f" (got {excerpt(err['input'])})" if not isinstance(err["input"], dict) else ""
        hint = _HINTS.get(err["type"])
        if hint:
            msg += f"; {hint}"
    extra = f" (and {len(exc.errors()) - 1} more problem(s))" if len(exc.errors()) > 1 else ""
    return ScenarioError(msg + extra, field=field or None, source=source)


def _strip(message: str, field: str | None) -> str:
    return message[len(field) + 2 :] if field and message.startswith(f"{field}: ") else message


def _join(outer: str, inner: str | None) -> str | None:
    if not inner:
        return outer or None
    return f"{outer}.{inner}" if outer else inner


