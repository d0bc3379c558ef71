"""Scenario files: TOML, JSON and YAML with the same fields, loaded safely and saved back losslessly."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from .core.geometry import BASE_DIR
from .core.scenario import Scenario
from .core.validation import scenario_error
from .errors import ScenarioError

FORMATS = {".toml": "toml", ".json": "json", ".yaml": "yaml", ".yml": "yaml"}

def scenario_from_dict(data: Any, *, source: str | None = None, base_dir: Path | str = ".") -> Scenario:
    """Build a validated ``Scenario`` from plain data; every failure is a ``ScenarioError`` naming the field."""
    if not isinstance(data, dict):
        raise ScenarioError("the document must be a table/mapping of scenario fields", source=source)
    from .geo import localized

    token = BASE_DIR.set(str(base_dir))
    try:
        with localized(data, base_dir=base_dir) as local:  # geodetic entries, DEM, airspace -> ENU
            return Scenario.model_validate(local)
    except ScenarioError as exc:
        message = str(exc)
        if exc.field and message.startswith(f"{exc.field}: "):
            message = message[len(exc.field) + 2 :]
        raise ScenarioError(message, field=exc.field, source=source) from None
    except ValidationError as exc:
        raise scenario_error(exc, data, source) from None
    finally:
        BASE_DIR.reset(token)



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
