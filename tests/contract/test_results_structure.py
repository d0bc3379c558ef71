"""Package structure (issue 17): no import cycles, no private names across modules, layers point down.

Read from the source with ``ast`` (every import statement, at module level or inside a function, except
those under ``if TYPE_CHECKING:``), so a lazy import counts as much as an eager one.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest
from conftest import ROOT

SRC = ROOT / "src"
PKG = "skyroute"
# Modules every layer may use: they import nothing of skyroute but each other.
BASE = {"skyroute.errors", "skyroute.checks", "skyroute.encoding", "skyroute.limits"}
# Private modules of another package imported on purpose: none (the replanner's warm start goes through
# the planners' public ``warm_start=``).
KNOWN_PRIVATE: set[tuple[str, str]] = set()


def _modules() -> dict[str, tuple[Path, bool]]:
    out = {}
    for path in sorted((SRC / PKG).rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_pkg else parts)] = (path, is_pkg)
    return out


MODULES = _modules()


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return skip


@functools.cache  # every check reads the same source: parse each module once per run
def _imports(module: str) -> list[tuple[str, str | None]]:
    """(imported module, imported name or None) of every import in ``module`` that names a skyroute module."""
    path, is_pkg = MODULES[module]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = _type_checking_nodes(tree)
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out += [(a.name, None) for a in node.names if a.name.split(".")[0] == PKG]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                here = module.split(".") if is_pkg else module.split(".")[:-1]
                base = ".".join(here[: len(here) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            if base.split(".")[0] != PKG:
                continue
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.append((sub, None) if sub in MODULES else (base, a.name))
    return out


@functools.cache
def _graph() -> dict[str, set[str]]:
    return {m: {t for t, _ in _imports(m) if t in MODULES and t != m} for m in MODULES}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    # Tarjan's strongly connected components, iteratively; a component of 2+ modules is a cycle.
    index, low, stack, on, comps, counter = {}, {}, [], set(), [], [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    comps.append(sorted(comp))
    return comps


def test_the_cycle_finder_finds_a_planted_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles():
    assert _cycles(_graph()) == []


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def test_no_private_names_imported_across_modules():
    bad = []
    for m in MODULES:
        for target, name in _imports(m):
            if name is not None and _private(name):
                bad.append(f"{m} imports {target}.{name}")
            # A private module is its package's business: only modules of that package import it.
            parts = target.split(".")
            for k, part in enumerate(parts):
                owner = ".".join(parts[:k])
                if _private(part) and not (m == owner or m.startswith(owner + ".")) \
                        and (m, ".".join(parts[: k + 1])) not in KNOWN_PRIVATE:
                    bad.append(f"{m} imports the private module {target}")
    assert bad == []


def _layer(module: str) -> str:
    return module if module in BASE else ".".join(module.split(".")[:2])


@pytest.mark.parametrize(("layer", "allowed"), [
    ("skyroute.core", {"skyroute.core"}),
    ("skyroute.weights", {"skyroute.core", "skyroute.weights"}),
    ("skyroute.refine", {"skyroute.core", "skyroute.refine"}),
])  # fmt: skip
def test_lower_layers_import_nothing_above_them(layer, allowed):
    bad = sorted(f"{m} -> {t}" for m, targets in _graph().items() if _layer(m) == layer
                 for t in targets if _layer(t) not in allowed | BASE)
    assert bad == []


def test_base_modules_import_only_each_other():
    bad = sorted(f"{m} -> {t}" for m in BASE & set(MODULES) for t in _graph()[m] if t not in BASE)
    assert bad == []


def test_the_installed_package_never_imports_the_benchmarks():
    bad = [m for m in MODULES for node in ast.walk(ast.parse(MODULES[m][0].read_text(encoding="utf-8")))
           if isinstance(node, ast.Import | ast.ImportFrom)
           and any((getattr(node, "module", None) or a.name).split(".")[0] == "benchmarks" for a in node.names)]
    assert bad == []


def test_the_import_reader_sees_lazy_relative_imports():
    # A known lazy import (inside a function, two levels up) is in the graph: the checks above read
    # every import, not only the module-level ones.
    assert "skyroute.io" in _graph()["skyroute.api"]
    assert ("skyroute.core.planners", "make_planner") in _imports("skyroute.studies.spec")
