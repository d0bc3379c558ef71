"""Scenario files: TOML, JSON and YAML with the same fields, loaded safely and saved back losslessly."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from . import limits
from .core.fields import BASE_DIR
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



class _BoundedLoader:
    """Factory of a PyYAML SafeLoader that refuses documents whose alias expansion exceeds a node budget.

    Aliases make a YAML document a graph: eight levels of ``a: &a [*b, *b, ...]`` are 577 bytes that
    expand to 10^8 list items. Composition is cheap (nodes are shared); what hangs is everything that
    walks the expanded tree afterwards (validation, repr). The expanded size is counted on the node
    graph, each shared node once, before any Python object is built.
    """

    _cls = None

    @classmethod
    def get(cls):
        if cls._cls is None:
            import yaml

            class Loader(yaml.SafeLoader):
                def construct_document(self, node):
                    _check_yaml_size(node, self.name)
                    return super().construct_document(node)

            cls._cls = Loader
        return cls._cls


def _check_yaml_size(root, source) -> None:
    """Expanded node count and depth of a composed YAML graph, each shared node computed once."""
    budget = limits.limit("yaml_nodes")
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if key in size:
            continue
        children = _yaml_children(node)
        if not done:
            stack.append((node, True))
            stack.extend((c, False) for c in children if id(c) not in size)
            if len(stack) > 4 * budget:  # a recursive alias (a cycle) or a graph too large to walk
                size[key] = budget + 1
                break
            continue
        size[key] = 1 + sum(size.get(id(c), 1) for c in children)
        depth[key] = 1 + max((depth.get(id(c), 1) for c in children), default=0)
    src = source if source and not str(source).startswith("<") else None
    limits.check("yaml_nodes", max(size.values(), default=0), field="(document)", source=src)
    limits.check("nesting_depth", max(depth.values(), default=0), field="(document)", source=src)


def _yaml_children(node) -> list:
    value = getattr(node, "value", None)
    if isinstance(value, list):
        return [c for item in value for c in (item if isinstance(item, tuple) else (item,))]
    return []


def parse_document(text: str, fmt: str, *, source: str | None = None) -> Any:
    """Parse ``text`` as toml | json | yaml with safe loaders; parse errors carry line and column.

    Documents nested deeper than ``limits.LIMITS["nesting_depth"]`` or YAML whose aliases expand beyond
    ``limits.LIMITS["yaml_nodes"]`` nodes are refused before they are built.
    """
    text = text.removeprefix("\ufeff")  # a UTF-8 byte-order mark is not part of the document
    if fmt not in ("toml", "json", "yaml"):
        raise ScenarioError(f"unknown format {fmt!r}; use .toml, .json or .yaml", source=source)
    kind = fmt.upper()
    try:
        if fmt == "toml":
            data = tomllib.loads(text)
        elif fmt == "json":
            data = json.loads(text)
        else:
            loader = _BoundedLoader.get()(text)
            loader.name = source or "<string>"
            try:
                data = loader.get_single_data()
            finally:
                loader.dispose()
    except ScenarioError:
        raise
    except RecursionError:
        raise ScenarioError(f"{kind} document is nested too deeply (limit {limits.limit('nesting_depth')} levels)",
                            field="(document)", source=source) from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"malformed TOML: {limits.one_line(str(exc), 200)}", source=source) from None
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}", source=source) from None
    except Exception as exc:  # yaml.YAMLError and friends
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(f"malformed YAML{where}: {limits.one_line(str(problem), 200)}", source=source) from None
    check_document(data, source=source)
    return data


def check_document(data: Any, *, source: str | None = None) -> None:
    """Nesting depth, string lengths and list sizes of parsed data against ``skyroute.limits``, naming the field."""
    depth_bound = limits.limit("nesting_depth")
    depth = limits.nesting_depth(data, depth_bound)
    limits.check("nesting_depth", depth, field="(document)", source=source)
    chars = limits.limit("string_chars")
    stack: list[tuple[Any, str]] = [(data, "")]
    while stack:
        node, path = stack.pop()
        if isinstance(node, str):
            limits.check("string_chars", len(node), field=path or "(document)", source=source)
        elif isinstance(node, dict):
            for k, v in node.items():
                if isinstance(k, str) and len(k) > chars:
                    limits.check("string_chars", len(k), field=path or "(document)", source=source)
                stack.append((v, f"{path}.{k}" if path else str(k)))
        elif isinstance(node, list | tuple):
            limits.check("list_items", len(node), field=path or "(document)", source=source)
            stack.extend((v, f"{path}[{i}]") for i, v in enumerate(node))


def read_text(path: str | Path, *, what: str = "file") -> str:
    """Text of a UTF-8 file, bounded by ``limits.LIMITS["file_bytes"]``; directories and binary files refused.

    Every failure is a one-line ``ScenarioError`` naming the file; a leading byte-order mark is dropped.
    """
    path = Path(path)
    source = str(path)
    try:
        if path.is_dir():
            raise ScenarioError(f"is a directory, not a {what}", source=source)
        size = path.stat().st_size
    except FileNotFoundError:
        raise ScenarioError("file not found", source=source) from None
    except OSError as exc:
        raise ScenarioError(f"cannot read file: {exc.strerror or exc}", source=source) from None
    limits.check("file_bytes", size, field="(file)", source=source)
    try:
        with open(path, "rb") as f:
            raw = f.read(int(limits.limit("file_bytes")) + 1)
    except OSError as exc:
        raise ScenarioError(f"cannot read file: {exc.strerror or exc}", source=source) from None
    limits.check("file_bytes", len(raw), field="(file)", source=source)
    if b"\x00" in raw[:65536]:
        raise ScenarioError(f"is a binary file, not a {what} (UTF-8 text)", source=source)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"is not UTF-8 text (invalid byte at offset {exc.start}); save it as UTF-8", source=source) from None


def load_scenario(path: str | Path) -> Scenario:
    """Load a scenario file (.toml, .json, .yaml/.yml). Raises ``ScenarioError`` naming file and field."""
    path = Path(path)
    source = str(path)
    fmt = FORMATS.get(path.suffix.lower())
    if path.is_dir():
        raise ScenarioError("is a directory, not a scenario file", source=source)
    if fmt is None:
        raise ScenarioError(f"unknown file type {limits.excerpt(path.suffix)}; use .toml, .json or .yaml", source=source)
    text = read_text(path, what="scenario file")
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
