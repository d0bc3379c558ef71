"""A self-contained HTML report of a results folder (plan, trajectory, simulation, study).

Figures are embedded as base64 PNGs, so the single ``report.html`` opens anywhere without its folder.
"""

from __future__ import annotations

import base64
import csv
import html
import json
from pathlib import Path

from .errors import ScenarioError

_CSS = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; color: #222; }
h1 { font-size: 1.6em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: .6em 0; font-size: .9em; }
td, th { border: 1px solid #ddd; padding: .25em .6em; text-align: right; }
th { background: #f4f4f4; } td:first-child, th:first-child { text-align: left; }
img { max-width: 100%; border: 1px solid #eee; margin: .4em 0; }
.status { font-weight: bold; } .ok { color: #1a7f37; } .bad { color: #c62828; }
"""


def _table(rows: list[dict], columns: list[str] | None = None, limit: int = 200) -> str:
    if not rows:
        return "<p><em>no rows</em></p>"
    cols = columns or list(rows[0].keys())
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in cols)
    body = []
    for r in rows[:limit]:
        cells = []
        for c in cols:
            v = r.get(c)
            if isinstance(v, float):
                v = f"{v:.6g}"
            cells.append(f"<td>{html.escape('' if v is None else str(v))}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    more = f"<p><em>{len(rows) - limit} more rows not shown</em></p>" if len(rows) > limit else ""
    return f"<table><tr>{head}</tr>{''.join(body)}</table>{more}"


def _kv(d: dict) -> str:
    return _table([{"key": k, "value": v if not isinstance(v, dict | list) else json.dumps(v)[:200]} for k, v in d.items()])


def _status(s) -> str:
    ok = str(s).upper() in ("SUCCESS", "TRUE", "APPROXIMATE")
    return f'<span class="status {"ok" if ok else "bad"}">{html.escape(str(s))}</span>'


def _plan_section(data: dict, title: str) -> str:
    parts = [f"<h2>{html.escape(title)}</h2>",
             f"<p>{html.escape(str(data.get('planner', '')))} on {html.escape(str(data.get('scenario', '')))}: {_status(data.get('status'))} "
             f"{html.escape(str(data.get('message') or ''))}</p>"]
    cost = data.get("cost") or {}
    terms = cost.get("terms") or {}
    if terms:
        rows = [{"term": t, **{k: v for k, v in d.items()}} for t, d in terms.items()]
        parts.append(_table(rows))
        parts.append(f"<p>total {cost.get('total', float('nan')):.6g}, penalty {cost.get('penalty', 0):.4g}</p>")
        if cost.get("violations"):
            parts.append("<h3>violations</h3>" + _kv(cost["violations"]))
    summary = {k: data[k] for k in ("length", "inflection_points", "iterations", "iterations_to_converge", "wall_time_s", "seed") if k in data}
    if summary:
        parts.append(_kv(summary))
    for key in ("solve", "verification"):
        if isinstance(data.get(key), dict):
            parts.append(f"<h3>{key}</h3>" + _kv(data[key]))
    return "\n".join(parts)


def _simulation_section(data: dict) -> str:
    parts = ["<h2>Simulation</h2>", f"<p>status {_status(data.get('status'))}</p>"]
    summary = {k: v for k, v in data.items() if not isinstance(v, list | dict)}
    parts.append(_kv(summary))
    events = data.get("events") or []
    if events and isinstance(events[0], dict):
        parts.append("<h3>events</h3>" + _table(events))
    return "\n".join(parts)


def _csv_section(path: Path) -> str:
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    cols = [c for c in (rows[0].keys() if rows else []) if c != "path"][:16]
    return f"<h2>Study table: {html.escape(path.name)} ({len(rows)} rows)</h2>" + _table(rows, cols, limit=100)


def build_report(folder: Path, out: Path | None = None) -> Path:
    """Render ``folder``'s results (JSON, CSV, PNG) into one self-contained HTML file; returns its path."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ScenarioError("not a folder of results", source=str(folder))
    sections = []
    found = False
    for name, title in (("plan.json", "Plan"), ("trajectory.json", "Trajectory")):
        p = folder / name
        if p.is_file():
            sections.append(_plan_section(_load(p), title))
            found = True
    for p in sorted(folder.glob("simulation*.json")) + sorted(folder.glob("flight*.json")):
        sections.append(_simulation_section(_load(p)))
        found = True
    for p in sorted(folder.glob("*.csv")):
        sections.append(_csv_section(p))
        found = True
    for p in sorted(folder.glob("summary*.json")):
        sections.append(f"<h2>{html.escape(p.stem)}</h2><pre>{html.escape(json.dumps(_load(p), indent=2)[:20000])}</pre>")
        found = True
    images = sorted(folder.glob("*.png"))
    if images:
        sections.append("<h2>Figures</h2>")
        for img in images:
            b64 = base64.b64encode(img.read_bytes()).decode("ascii")
            sections.append(f'<figure><img alt="{html.escape(img.name)}" src="data:image/png;base64,{b64}"><figcaption>{html.escape(img.name)}</figcaption></figure>')
        found = True
    if not found:
        raise ScenarioError("no plan.json, trajectory.json, simulation.json, study CSV or PNG figures found", source=str(folder))
    doc = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>skyroute report: {html.escape(folder.name)}</title>"
           f"<style>{_CSS}</style></head><body><h1>skyroute report — {html.escape(folder.name)}</h1>{''.join(sections)}</body></html>")
    out = out or folder / "report.html"
    out.write_text(doc, encoding="utf-8")
    return out


def _load(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}", source=str(path)) from None
