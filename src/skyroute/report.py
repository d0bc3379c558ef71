"""A self-contained HTML report of a results folder (plan, trajectory, simulation, flight, study).

The page is rendered by Jinja2 from ``templates/report.html.j2`` (autoescaped): a generated narrative
(what was planned, which constraints bind, which refinement stages fell back and why), the scenario,
tables rounded to four significant digits, and every figure embedded (PNG and GIF as base64, the 3D
view as a data-URI frame), so the single ``report.html`` opens anywhere without its folder. For a
study: the outcome columns of every run, the Monte-Carlo statistics, the stability interval of each
weight, and the runs that failed with their reasons.
"""

from __future__ import annotations

import base64
import csv
import json
import math
from pathlib import Path

from .errors import ScenarioError

TEMPLATE = "report.html.j2"
SUCCESS = ("SUCCESS", "APPROXIMATE")
TEXT_COLUMNS = {"term", "key", "value", "variant", "variant_kind", "variant_term", "planner", "status", "message",
                "refine_status", "scenario", "kind", "stage", "failures", "verified", "reason", "changed", "run"}
# A study's outcome columns, in reading order; those empty in every row are dropped.
STUDY_COLUMNS = ("variant", "variant_kind", "variant_term", "variant_factor", "planner", "seed", "status", "total",
                 "penalty", "objective", "length", "inflection_points", "max_turn_deg", "min_clearance",
                 "iterations", "plan_time_s", "refine_status", "refined_total", "refined_length",
                 "refined_min_clearance", "refine_time_s")
CAPTIONS = {
    "plan": "the plan over the world (top view), its weighted cost terms and, for colonies, convergence",
    "trajectory": "the refined trajectory over the plan, its turn and climb against the limits, the altitude profile",
    "side": "side view: altitude along the route over the ground (sampled at terrain resolution), band and climb limit",
    "view3d": "interactive 3D view: terrain, solids, no-fly volumes, threat ranges, plan and trajectory",
    "simulation": "the simulated flight by mode over the world",
    "repulsion": "repulsion and clearance against time, sensor faults shaded",
    "flight": "the flight: global plan, flown path, replanned pieces, moving obstacles along their tracks",
    "pieces": "each replanned piece, zoomed, with the world as it was when planned",
    "clearance": "true clearance against time with detections and replans",
    "tornado": "one weight at a time: the metric at each weight's lowest and highest factor",
    "scatter": "the metric against each weight over all runs",
    "routes": "the distinct routes of the study",
}


def num(value) -> str:
    """A table cell: floats to four significant digits (no 17-digit noise), booleans as yes/no."""
    if value is None or value == "":
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        if value != 0 and (abs(value) >= 1e6 or abs(value) < 1e-3):
            return f"{value:.3e}"
        return f"{value:.4g}" if abs(value) < 1e4 else f"{value:.0f}"
    if isinstance(value, list | tuple):
        return "; ".join(num(v) for v in value) if value else "—"
    if isinstance(value, dict):
        return ", ".join(f"{k} {num(v)}" for k, v in value.items())
    return str(value)


def _load(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}", source=str(path)) from None


def _scenario_summary(data: dict) -> tuple[dict | None, object]:
    src = data.get("scenario_file")
    if not src or not Path(src).is_file():
        return None, None
    from .io import load_scenario

    try:
        s = load_scenario(src)
    except Exception:  # a moved or edited scenario file must not stop the report
        return None, None
    v = s.vehicle
    kinds: dict[str, int] = {}
    for sh in s.obstacles:
        kinds[sh.type] = kinds.get(sh.type, 0) + 1
    summary = {"name": s.name, "file": src, "dimension": f"{s.dim}D",
               "bounds (m)": f"{list(s.bounds.min)} .. {list(s.bounds.max)}",
               "start → goal": f"{list(s.start.position)} → {list(s.goal.position)} (straight {s.straight_distance:.1f} m)",
               "vehicle": f"speed {v.speed:g} m/s, radius {v.radius:g} m, turn ≤ {v.max_turn_deg:g}°, "
                          f"climb ≤ {v.max_climb_deg:g}°, dive ≤ {v.max_dive_deg:g}°"
                          + (f", altitude {v.altitude.min:g}-{v.altitude.max:g} m AGL" if v.altitude else ""),
               "obstacles": ", ".join(f"{n} {k}" for k, n in kinds.items()) or "none",
               "no-fly zones": len(s.no_fly), "threats": ", ".join(t.label(i) for i, t in enumerate(s.threats)) or "none",
               "terrain": "yes" if s.terrain is not None else "none", "events": len(s.events)}
    return summary, s


def _cost_rows(cost: dict) -> list[dict]:
    terms = (cost or {}).get("terms") or {}
    return [{"term": t, **d} for t, d in terms.items()]


def _plan_section(data: dict, title: str) -> dict:
    tables = []
    rows = _cost_rows(data.get("cost"))
    if rows:
        cols = ["term"] + [c for c in rows[0] if c != "term"]
        tables.append({"title": "cost by term", "rows": rows, "columns": cols})
    facts = {k: data[k] for k in ("planner", "length", "inflection_points", "iterations", "iterations_to_converge",
                                  "wall_time_s", "seed") if k in data}
    cost = data.get("cost") or {}
    facts.update({k: cost[k] for k in ("total", "penalty") if k in cost})
    tables.append({"title": "facts", "rows": [{"key": k, "value": v} for k, v in facts.items()], "columns": ["key", "value"]})
    if cost.get("violations"):
        tables.append({"title": "hard-limit violations", "columns": ["key", "value"],
                       "rows": [{"key": k, "value": v} for k, v in cost["violations"].items()]})
    if isinstance(data.get("verification"), dict):
        ver = {k: v for k, v in data["verification"].items() if k != "colliding_segments"}
        tables.append({"title": "independent verification (FCL, limits)", "columns": ["key", "value"],
                       "rows": [{"key": k, "value": v} for k, v in ver.items()]})
    stages = data.get("stages") or []
    if stages:
        tables.append({"title": "refinement stages", "columns": ["stage", "verified", "length", "objective", "time_s", "message", "failures"],
                       "rows": stages})
    status = data.get("status")
    return {"title": title, "status": status, "ok": str(status) in SUCCESS, "message": data.get("message"), "tables": tables}


def _run_section(data: dict, title: str) -> dict:
    facts = {k: v for k, v in data.items() if not isinstance(v, list | dict) and k not in ("status", "message")}
    tables = [{"title": "facts", "rows": [{"key": k, "value": v} for k, v in facts.items()], "columns": ["key", "value"]}]
    events = [e for e in data.get("events") or [] if isinstance(e, dict)]
    if events:
        cols = [c for c in events[0] if not isinstance(events[0][c], list | dict)]
        tables.append({"title": f"events ({len(events)})", "rows": events, "columns": cols, "scroll": True})
    status = data.get("status")
    return {"title": title, "status": status, "ok": str(status) in SUCCESS, "message": data.get("message"), "tables": tables}


def _read_csv(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k, v in r.items():
            if v in ("", None):
                r[k] = None
                continue
            try:
                r[k] = int(v) if v.lstrip("-").isdigit() else float(v)
            except (ValueError, AttributeError):
                pass
    return rows


def _study_section(path: Path, summary: dict | None) -> tuple[dict, list[str]]:
    rows = _read_csv(path)
    cols = [c for c in STUDY_COLUMNS if any(r.get(c) is not None for r in rows)]
    tables = [{"title": f"runs ({len(rows)}): outcome columns", "rows": rows, "columns": cols, "scroll": True,
               "note": "one row per run; weights and raw terms are in the CSV"}]
    summary = summary or {}
    if summary.get("monte_carlo"):
        mc = summary["monte_carlo"]
        tables.append({"title": "statistics over runs (cost)", "rows": mc, "columns": list(mc[0])})
    stability = summary.get("stability") or []
    if stability:
        scols = [c for c in ("term", "planner", "seed", "base_weight", "weight_low", "weight_high", "factor_low",
                             "factor_high", "changed_low", "changed_high", "metric", "threshold") if c in stability[0]]
        tables.append({"title": "stability interval per weight", "rows": stability, "columns": scols,
                       "note": "the weight range (others renormalised) over which the base route stays within the "
                               "threshold; changed_* is the first factor that moved it (— : none in the sweep)"})
    failed = [r for r in rows if str(r.get("status")) not in SUCCESS
              or (r.get("refine_status") not in (None, "SUCCESS", "APPROXIMATE"))]
    tables.append({"title": f"failed runs ({len(failed)})", "rows": failed,
                   "columns": [c for c in ("variant", "planner", "seed", "status", "refine_status", "message") if c in (rows[0] if rows else {})]})
    n_ok = len(rows) - len(failed)
    narrative = [f"The study {path.parent.name!r} holds {len(rows)} runs ({n_ok} with a usable result, {len(failed)} failed)"
                 + (f"; {summary['total_runs']} were planned and the study is {'complete' if summary.get('complete') else 'incomplete'}" if "total_runs" in summary else "") + "."]
    if stability:
        def width(si):
            lo, hi, base = si.get("weight_low"), si.get("weight_high"), si.get("base_weight") or 1.0
            return (hi - lo) / base if lo is not None and hi is not None else math.inf
        tight = min(stability, key=width)
        narrative.append(f"The route is most sensitive to the {tight['term']} weight: it stays for weights in "
                         f"[{num(tight.get('weight_low'))}, {num(tight.get('weight_high'))}] around the base {num(tight.get('base_weight'))}.")
    if summary.get("monte_carlo"):
        m = summary["monte_carlo"][0]
        narrative.append(f"Over the runs of {m.get('planner')}, the cost was {num(m.get('mean'))} ± {num(m.get('std'))} "
                         f"(best {num(m.get('best'))}, worst {num(m.get('max'))}).")
    return {"title": f"Study: {path.name}", "status": None, "tables": tables}, narrative


def _narrate_plan(plan: dict | None, traj: dict | None, scenario) -> list[str]:
    out = []
    if plan:
        cost = plan.get("cost") or {}
        terms = sorted(((t, d.get("weighted", 0.0)) for t, d in (cost.get("terms") or {}).items()), key=lambda x: -(x[1] or 0))
        top = ", ".join(f"{t} ({num(v)})" for t, v in terms[:2] if v)
        out.append(f"{plan.get('planner')} planned a {num(plan.get('length'))} m route on {plan.get('scenario')}"
                   + (f" (straight distance {scenario.straight_distance:.1f} m)" if scenario is not None else "")
                   + f" in {num(plan.get('wall_time_s'))} s: {plan.get('status')}."
                   + (f" The largest weighted cost terms are {top}." if top else "")
                   + (" It breaks hard limits (" + ", ".join(f"{k} {num(v)}" for k, v in cost["violations"].items() if v) + ") that refinement must repair."
                      if any((cost.get("violations") or {}).values()) else ""))
    if traj:
        solve = traj.get("solve") or {}
        out.append(f"Refinement ended {traj.get('status')} after {num(solve.get('wall_time_s'))} s: {traj.get('message') or 'ok'}.")
        if solve.get("binding"):
            out.append(f"The binding constraint at the solver's end: {solve['binding']}.")
        out += _binding_limits(traj.get("verification") or {}, scenario)
        fell = [s for s in traj.get("stages") or [] if not s.get("verified") and s.get("failures")]
        if fell:
            out.append("Stages that did not verify, and why: " + "; ".join(
                f"{s['stage']} ({', '.join(s['failures'][:2])})" for s in fell) + ".")
    return out


def _binding_limits(ver: dict, scenario) -> list[str]:
    if scenario is None or not ver:
        return []
    v = scenario.vehicle
    near = []
    for key, limit, what in (("max_turn_deg", v.max_turn_deg, "turn"), ("max_climb_deg", v.max_climb_deg, "climb"),
                             ("max_dive_deg", v.max_dive_deg, "dive")):
        val = ver.get(key)
        if val is not None and limit and val >= 0.98 * limit:
            near.append(f"the {what} limit ({num(val)}° of {limit:g}°)")
    clearance = ver.get("min_clearance")
    if clearance is not None and clearance < 0.02 * max(scenario.feature_size, 1e-9):
        near.append(f"obstacle clearance ({num(clearance)} m)")
    return [("Limits that bind on the result: " + ", ".join(near) + ".") if near else
            "No turn, climb or clearance limit is within 2 % of binding on the result."]


def _figures(folder: Path) -> list[dict]:
    figs = []
    for p in sorted(folder.iterdir()):
        kind = {".png": "image/png", ".gif": "image/gif", ".html": "html"}.get(p.suffix.lower())
        if kind is None or p.name == "report.html":
            continue
        data = base64.b64encode(p.read_bytes()).decode("ascii")
        figs.append({"name": p.name, "kind": "html" if kind == "html" else "img", "mime": kind, "data": data,
                     "caption": CAPTIONS.get(p.stem.split("_")[0], p.stem.replace("_", " "))})
    return figs


def build_report(folder: Path, out: Path | None = None) -> Path:
    """Render ``folder``'s results (JSON, CSV, PNG, GIF, 3D HTML) into one self-contained HTML file; returns its path."""
    import jinja2

    folder = Path(folder)
    if not folder.is_dir():
        raise ScenarioError("not a folder of results", source=str(folder))
    sections, narrative = [], []
    plan = _load(folder / "plan.json") if (folder / "plan.json").is_file() else None
    traj = _load(folder / "trajectory.json") if (folder / "trajectory.json").is_file() else None
    scenario_summary, scenario = _scenario_summary(traj or plan or {})
    if plan:
        sections.append(_plan_section(plan, "Plan"))
    if traj:
        sections.append(_plan_section(traj, "Trajectory (refined)"))
    narrative += _narrate_plan(plan, traj, scenario)
    for p in sorted(folder.glob("simulation*.json")) + sorted(folder.glob("flight*.json")):
        data = _load(p)
        sections.append(_run_section(data, f"{'Flight' if p.stem.startswith('flight') else 'Simulation'}: {p.name}"))
        if scenario_summary is None:
            scenario_summary, scenario = _scenario_summary(data)
        narrative.append(f"{p.stem.capitalize()} on {data.get('scenario') or data.get('scenario_name')}: {data.get('status')}"
                         + (f", {num(data.get('length'))} m flown" if data.get("length") is not None else "")
                         + (f", min clearance {num(data.get('min_clearance'))} m" if data.get("min_clearance") is not None else "")
                         + (f" — {data['message']}" if data.get("message") else "") + ".")
    summaries = {p.stem: _load(p) for p in sorted(folder.glob("summary*.json"))}
    for p in sorted(folder.glob("*.csv")):
        sec, words = _study_section(p, summaries.get("summary_study") or next(iter(summaries.values()), None))
        sections.append(sec)
        narrative += words
    figures = _figures(folder)
    if not sections and not figures:
        raise ScenarioError("no plan.json, trajectory.json, simulation.json, flight.json, study CSV or figures found",
                            source=str(folder))
    if not narrative:
        narrative = [f"The folder holds {len(figures)} figure(s) and no result files."]
    env = jinja2.Environment(loader=jinja2.PackageLoader("skyroute", "templates"), autoescape=True,
                             undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    env.filters["num"] = num
    html = env.get_template(TEMPLATE).render(title=folder.resolve().name, folder=str(folder), narrative=narrative,
                                             scenario=scenario_summary, sections=sections, figures=figures,
                                             text_columns=TEXT_COLUMNS)
    out = Path(out) if out is not None else folder / "report.html"
    out.write_text(html, encoding="utf-8")
    return out
