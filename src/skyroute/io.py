"""Scenario files: TOML, JSON and YAML with the same fields, loaded safely and saved back losslessly."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from .core.scenario import Scenario
from .errors import ScenarioError

FORMATS = {".toml": "toml", ".json": "json", ".yaml": "yaml", ".yml": "yaml"}

# Advice appended to pydantic's terse messages, keyed by its error type.
_HINTS = {
    "missing": "add it",
    "extra_forbidden": "remove it or check its spelling",
    "greater_than": "give a larger value",
    "greater_than_equal": "give a larger value",
    "less_than_equal": "give a smaller value",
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


def scenario_from_dict(data: Any, *, source: str | None = None, base_dir: Path | str = ".") -> Scenario:
    """Build a validated ``Scenario`` from plain data; every failure is a ``ScenarioError`` naming the field."""
    if not isinstance(data, dict):
        raise ScenarioError("the document must be a table/mapping of scenario fields", source=source)
    try:
        return Scenario.model_validate(data, context={"base_dir": str(base_dir)})
    except ScenarioError as exc:
        raise ScenarioError(str(exc), source=source) from None
    except ValidationError as exc:
        err = exc.errors()[0]
        inner = (err.get("ctx") or {}).get("error")
        field = _field_path(tuple(err["loc"]), data)
        if isinstance(inner, ScenarioError):
            raise ScenarioError(_strip(str(inner), inner.field), field=_join(field, inner.field), source=source) from None
        msg = err["msg"]
        if err["type"] == "union_tag_invalid":
            msg = f"unknown shape type {err['ctx'].get('tag')!r}; expected one of {err['ctx'].get('expected_tags')}"
        elif err["type"] == "union_tag_not_found":
            msg = "missing `type`; give one of circle, sphere, box, cylinder, cone, ellipsoid, prism, annulus, mesh"
        else:
            msg = re.sub(r"^Value error, ", "", msg)
            if "input" in err and err["type"] not in ("missing",):
                msg += f" (got {err['input']!r})" if not isinstance(err["input"], dict) else ""
            hint = _HINTS.get(err["type"])
            if hint:
                msg += f"; {hint}"
        extra = f" (and {len(exc.errors()) - 1} more problem(s))" if len(exc.errors()) > 1 else ""
        raise ScenarioError(msg + extra, field=field or None, source=source) from None


def _strip(message: str, field: str | None) -> str:
    return message[len(field) + 2 :] if field and message.startswith(f"{field}: ") else message


def _join(outer: str, inner: str | None) -> str | None:
    if not inner:
        return outer or None
    return f"{outer}.{inner}" if outer else inner


def parse_document(text: str, fmt: str, *, source: str | None = None) -> Any:
    """Parse ``text`` as toml | json | yaml with safe loaders; parse errors carry line and column."""
    try:
        if fmt == "toml":
            return tomllib.loads(text)
        if fmt == "json":
            return json.loads(text)
        if fmt == "yaml":
            import yaml

            return yaml.safe_load(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"malformed TOML: {exc}", source=source) from None
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}", source=source) from None
    except Exception as exc:  # yaml.YAMLError and friends
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(f"malformed YAML{where}: {problem}", source=source) from None
    raise ScenarioError(f"unknown format {fmt!r}; use .toml, .json or .yaml", source=source)


def load_scenario(path: str | Path) -> Scenario:
    """Load a scenario file (.toml, .json, .yaml/.yml). Raises ``ScenarioError`` naming file and field."""
    path = Path(path)
    source = str(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise ScenarioError(f"unknown file type {path.suffix!r}; use .toml, .json or .yaml", source=source)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError("file not found", source=source) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"cannot read file: {exc}", source=source) from None
    data = parse_document(text, fmt, source=source)
    return scenario_from_dict(data, source=source, base_dir=path.parent)


def scenario_to_dict(scenario: Scenario) -> dict:
    """Plain data (JSON types) that ``scenario_from_dict`` turns back into an equal scenario."""
    return scenario.model_dump(mode="json", exclude_none=True)


def save_scenario(scenario: Scenario, path: str | Path) -> None:
    """Write ``scenario`` as TOML, JSON or YAML by the file's suffix."""
    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    data = scenario_to_dict(scenario)
    if fmt == "toml":
        import tomli_w

        path.write_text(tomli_w.dumps(data))
    elif fmt == "json":
        path.write_text(json.dumps(data, indent=2))
    elif fmt == "yaml":
        import yaml

        path.write_text(yaml.safe_dump(data, sort_keys=False))
    else:
        raise ScenarioError(f"unknown file type {path.suffix!r}; use .toml, .json or .yaml", source=str(path))
