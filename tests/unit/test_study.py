"""Studies (issue 7): weight variants, study files, executors, streaming + resume, analyses."""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES, write

import skyroute
from skyroute.core.terms import TERMS, Weights
from skyroute.errors import ScenarioError
from skyroute.studies import (
    COLUMNS,
    TIMING_COLUMNS,
    ResultsFile,
    RunSpec,
    Study,
    base_variant,
    decode_path,
    dirichlet,
    encode_path,
    execute_run,
    judgment_noise,
    judgment_steps,
    load_study,
    monte_carlo_stats,
    noisy_judgments,
    one_at_a_time,
    read_results,
    route_distance,
    run_study,
    simplify_path,
    stability_intervals,
    stepped_judgments,
    tornado_data,
)
from skyroute.weights.judgment_file import load_judgments
from skyroute.weights.matrix import SAATY_SCALE
from skyroute.weights.priorities import solve_ahp

PAPER_2D = str(EXAMPLES / "paper_2d.toml")
BASE = Weights.paper_default()


def small_study(**overrides) -> Study:
    """7 variants x 2 seeds = 14 runs on paper_2d at 1 m (a run takes ~10 ms)."""
    variants = (base_variant(BASE), *one_at_a_time(BASE, [0.25, 4.0], ["length", "obstacle"]),
                *dirichlet(BASE, 2, 30.0, seed=1))
    args = {"scenarios": (PAPER_2D,), "variants": variants, "planners": ("lattice",), "seeds": (0, 1),
            "resolution": 1.0, "name": "small"}
    args.update(overrides)
    return Study(**args)


def comparable(rows):
    return sorted(({k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows), key=lambda r: r["run_id"])


@pytest.fixture(scope="module")
def serial_rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("serial") / "rows.csv"
    summary = run_study(small_study(), out, executor="serial", progress=False)
    assert (summary.total, summary.already_done, summary.ran, summary.errors) == (14, 0, 14, 0)
    return read_results(out)


# ------------------------------------------------------------------------------------- variants


def test_one_at_a_time_scales_one_weight_and_renormalises():
    variants = one_at_a_time(BASE, [0.5, 1.0, 2.0], ["threat", "length"])
    assert [v.name for v in variants] == ["oat:threat*0.5", "oat:threat*2", "oat:length*0.5", "oat:length*2"]
    w0 = BASE.as_array()
    for v in variants:
        w = v.weights.as_array()
        k = TERMS.index(v.term)
        assert w.sum() == pytest.approx(1.0, abs=1e-12)
        assert w[k] == pytest.approx(v.factor * w0[k] / (1 - w0[k] + v.factor * w0[k]), rel=1e-12)
        others = np.delete(np.arange(7), k)
        # The other six keep their ratios to each other.
        np.testing.assert_allclose(w[others] / w[others].sum(), w0[others] / w0[others].sum(), rtol=1e-12)


def test_one_at_a_time_skips_zero_weights_and_rejects_bad_factors():
    assert one_at_a_time(Weights(length=1), [2.0], ["threat"]) == ()
    with pytest.raises(ScenarioError, match="factors\\[1\\]"):
        one_at_a_time(BASE, [0.5, -1.0])
    with pytest.raises(ScenarioError, match="terms\\[0\\]"):
        one_at_a_time(BASE, [0.5], ["speed"])


def test_dirichlet_is_seeded_centred_on_the_base_and_keeps_zeros():
    a = dirichlet(BASE, 5, 50.0, seed=7)
    b = dirichlet(BASE, 5, 50.0, seed=7)
    assert [v.weights for v in a] == [v.weights for v in b]
    assert [v.weights for v in dirichlet(BASE, 5, 50.0, seed=8)] != [v.weights for v in a]
    many = np.array([v.weights.as_array() for v in dirichlet(BASE, 4000, 50.0, seed=0)])
    np.testing.assert_allclose(many.sum(axis=1), 1.0, atol=1e-12)
    # Mean of Dirichlet(c * w) is w; the standard error here is < 0.001.
    np.testing.assert_allclose(many.mean(axis=0), BASE.as_array(), atol=0.004)
    zero = np.array([v.weights.as_array() for v in dirichlet(Weights(length=0.5, turn=0.5), 20, 10.0, seed=0)])
    assert np.all(zero[:, 2:] == 0.0) and np.all(zero[:, :2] > 0)


def test_stepped_judgments_stay_on_the_saaty_scale_and_move_one_judgment():
    matrix = load_judgments(EXAMPLES / "judgments_paper.toml").matrix
    moved = stepped_judgments(matrix, [1, 8])
    scale = np.array(SAATY_SCALE)
    for pair, _k, m in moved:
        a, b = pair.split("/")
        value = m[a, b]
        assert np.min(np.abs(scale - value) / scale) < 1e-12, (pair, value)
        diff = np.argwhere(~np.isclose(m.values, matrix.values))
        assert {tuple(sorted(d)) for d in diff.tolist()} == {tuple(sorted((m.criteria.index(a), m.criteria.index(b))))}
    by_key = {(p, k): m for p, k, m in moved}
    # "length/threat" = 0.8 is a_ij = 4: one step is 5 and 3; eight steps clip at 9 up, reach 1/6 down.
    assert by_key[("length/threat", 1)]["length", "threat"] == 5.0
    assert by_key[("length/threat", -1)]["length", "threat"] == 3.0
    assert by_key[("length/threat", 8)]["length", "threat"] == 9.0
    assert by_key[("length/threat", -8)]["length", "threat"] == pytest.approx(1 / 6)
    variants = judgment_steps(matrix, [1])
    assert len(variants) == 42  # 21 pairs, one step each way, none at the scale's ends
    v = next(v for v in variants if v.name == "judgments:length/threat+1")
    expected = solve_ahp(matrix.with_judgment("length", "threat", 5.0), on_inconsistent="accept")
    assert v.weights == expected.as_weights() and v.cr == pytest.approx(expected.cr)


def test_noisy_judgments_are_seeded_reciprocal_and_clipped_to_the_scale():
    matrix = load_judgments(EXAMPLES / "judgments_paper.toml").matrix
    mats = noisy_judgments(matrix, 2.0, 10, seed=3)
    values = np.array([m.values for m in mats])
    assert values.min() >= 1 / 9 - 1e-12 and values.max() <= 9 + 1e-12
    assert np.any(np.isclose(values, 9.0))  # sigma = 2 clips some judgments
    np.testing.assert_allclose(values * np.transpose(values, (0, 2, 1)), 1.0, rtol=1e-12)
    again = judgment_noise(matrix, 2.0, 10, seed=3)
    assert [v.weights for v in again] == [solve_ahp(m, on_inconsistent="accept").as_weights() for m in mats]


# --------------------------------------------------------------------------------- study files


def test_example_study_loads_with_the_documented_size():
    study = Study.from_file(EXAMPLES / "paper_2d_study.toml")
    assert study.n_runs == 102 and len(study.runs()) == 102
    assert study.planners == ("lattice",) and study.seeds == (0, 1, 2)
    base = study.variants[0]
    assert base.kind == "base"
    np.testing.assert_allclose(base.weights.as_array(), BASE.as_array(), atol=1e-9)
    assert len({r.run_id for r in study.runs()}) == 102


def test_study_file_resolves_paths_against_its_folder_and_builds_every_variant_kind(tmp_path):
    (tmp_path / "world.toml").write_text((EXAMPLES / "paper_2d.toml").read_text())
    (tmp_path / "j.toml").write_text((EXAMPLES / "judgments_paper.toml").read_text())
    path = write(tmp_path, """
        scenarios = ["world.toml"]
        planners = ["lattice"]
        seeds = 2
        refine = [false]
        [weights]
        base = "j.toml"
        [weights.one_at_a_time]
        factors = [0.5]
        terms = ["threat"]
        [weights.dirichlet]
        n = 2
        concentration = 20
        [weights.judgments]
        steps = [1]
        noise = 0.1
        n = 2
        seed = 4
    """, "study.toml")
    study = load_study(path)
    kinds = [v.kind for v in study.variants]
    assert kinds.count("base") == 1 and kinds.count("oat") == 1 and kinds.count("dirichlet") == 2
    assert kinds.count("judgments") == 42 and kinds.count("judgments_noise") == 2
    assert study.name == "study" and study.seeds == (0, 1)
    run = study.runs()[0]
    assert run.scenario == "world.toml" and Path(run.scenario_path) == (tmp_path / "world.toml").resolve()


BAD = [
    ("planners = ['lattice']", "scenarios", "is required"),
    ("scenarios = ['missing.toml']\nplanners = ['lattice']", "scenarios[0]", "no scenario file"),
    ("scenarios = ['{w}']\nplanners = ['lattice', 'warp-drive']", "planners[1]", "unknown planner 'warp-drive'"),
    ("scenarios = ['{w}']\nplanners = ['lattice']\nseeds = [0, -1]", "seeds[1]", "integer >= 0"),
    ("scenarios = ['{w}']\nplanners = ['lattice']\nrefine = 'yes'", "refine", "must be a list"),
    ("scenarios = ['{w}']\nplanners = ['lattice']\nresolution = 0", "resolution", "> 0"),
    ("scenarios = ['{w}']\nplanners = ['lattice']\nspeed = 3", "speed", "unknown key"),
    ("scenarios = ['{w}']\nplanners = ['lattice']\n[planner_params.lattice]\nbogus = 1", "planner_params.lattice", "bogus"),
    ("scenarios = ['{w}']\nplanners = ['lattice']\n[weights]\nbase = {{speed = 1}}", "weights.base", "unknown term"),
    ("scenarios = ['{w}']\nplanners = ['lattice']\n[weights]\nbase = 'nope.toml'", "weights.base", "no such file"),
    ("scenarios = ['{w}']\nplanners = ['lattice']\n[weights.one_at_a_time]\nfactors = [0.5, 'x']",
     "weights.one_at_a_time.factors[1]", "must be a float"),
    ("scenarios = ['{w}']\nplanners = ['lattice']\n[weights.dirichlet]\nn = 3\nconcentration = -1",
     "weights.dirichlet.concentration", "> 0"),
    ("scenarios = ['{w}']\nplanners = ['lattice']\n[weights.dirichlet]\nn = 3", "weights.dirichlet.concentration",
     "is required"),
    ("scenarios = ['{w}']\nplanners = ['lattice']\n[weights.judgments]\nsteps = [1]", "weights.judgments.file",
     "judgments file"),
    ("scenarios = ['{w}']\nplanners = ['lattice']\n[weights.oat]\nfactors = [2]", "weights.oat", "unknown key"),
]


@pytest.mark.parametrize(("text", "field", "message"), BAD, ids=[b[1] for b in BAD])
def test_bad_study_files_name_the_file_and_the_field(tmp_path, text, field, message):
    path = write(tmp_path, text.format(w=PAPER_2D), "study.toml")
    with pytest.raises(ScenarioError) as info:
        load_study(path)
    assert info.value.field == field
    assert str(info.value).startswith(f"{path}: {field}: ")
    assert message in str(info.value)


def test_toml_syntax_errors_name_the_file(tmp_path):
    path = write(tmp_path, "scenarios = [", "study.toml")
    with pytest.raises(ScenarioError, match="not valid TOML") as info:
        load_study(path)
    assert str(info.value).startswith(str(path))


def test_refine_options_are_checked_and_enter_the_run_id():
    pytest.importorskip("skyroute.refine.pipeline")
    with pytest.raises(ScenarioError, match="refine_options.speed"):
        small_study(refine=(True,), refine_options={"speed": 1})
    a = small_study(refine=(True,), refine_options={"stages": ["resample"]}).runs()[0]
    b = small_study(refine=(True,), refine_options={"stages": ["resample", "smooth"]}).runs()[0]
    assert a.run_id != b.run_id


def test_python_studies_validate_too():
    with pytest.raises(ScenarioError, match="planners\\[0\\]"):
        small_study(planners=("nope",))
    with pytest.raises(ScenarioError, match="used twice"):
        small_study(variants=(base_variant(BASE), base_variant(BASE)))
    with pytest.raises(ScenarioError, match="variants: must not be empty"):
        small_study(variants=())


# ---------------------------------------------------------------------------------- one run, ids


def test_run_ids_are_stable_and_depend_on_the_definition():
    runs = small_study().runs()
    assert len({r.run_id for r in runs}) == len(runs) == 14
    assert [r.run_id for r in runs] == [r.run_id for r in small_study().runs()]
    spec = runs[0]
    fields = {k: getattr(spec, k) for k in RunSpec.__dataclass_fields__}
    for change in ({"seed": 5}, {"planner_params": (("max_transitions", 10),)}, {"scenario_sha256": "0" * 64},
                   {"weights": (1.0,) + (0.0,) * 6}, {"refine": True}, {"resolution": 0.5}):
        assert RunSpec(**{**fields, **change}).run_id != spec.run_id, change
    # Where the scenario file lives is not part of the definition.
    assert RunSpec(**{**fields, "scenario_path": "/elsewhere/paper_2d.toml"}).run_id == spec.run_id


def test_a_row_holds_the_same_plan_as_calling_plan_directly(serial_rows):
    row = next(r for r in serial_rows if r["variant"] == "oat:length*4" and r["seed"] == 0)
    w = Weights.from_array([row[f"w_{t}"] for t in TERMS])
    direct = skyroute.plan(PAPER_2D, "lattice", weights=w, resolution=1.0)
    assert row["status"] == "SUCCESS" and row["total"] == direct.cost.total
    assert row["length"] == pytest.approx(direct.length, rel=1e-12)
    assert row["inflection_points"] == direct.inflection_points
    for t in TERMS:
        assert row[f"raw_{t}"] == direct.cost.raw[t] and row[f"norm_{t}"] == direct.cost.normalized[t]
    assert row["path"] == encode_path(direct.waypoints)
    np.testing.assert_array_equal(decode_path(row["path"]), simplify_path(direct.waypoints))
    world = direct.problem.world
    dense = world.min_clearance(direct.waypoints, samples_per_segment=64)
    assert row["min_clearance"] == pytest.approx(dense, abs=1.0 / 16)  # sampled at res/8
    assert sum(row[f"w_{t}"] for t in TERMS) == pytest.approx(1.0)
    assert row["max_turn_deg"] <= 45.0 + 1e-9  # paper_2d's turn limit, kept by the lattice optimum


def test_a_row_reads_back_from_the_file_exactly(serial_rows):
    spec = small_study().runs()[3]
    fresh = execute_run(spec)
    (stored,) = [r for r in serial_rows if r["run_id"] == spec.run_id]
    assert comparable([fresh]) == comparable([stored])


def test_a_failing_run_becomes_an_error_row():
    spec = RunSpec("x", PAPER_2D, "0" * 64, "lattice", 0, "base", tuple(BASE.as_array()), resolution=1.0)
    row = execute_run(spec)
    assert row["status"] == "ERROR" and "changed since the study was loaded" in row["message"]
    assert set(row) == set(COLUMNS)


def test_path_encoding_is_compact_and_round_trips():
    wp = np.array([[0, 20], [1, 19], [2, 18], [2.5, 18], [3, 18], [3, 17.123456789]])
    text = encode_path(wp)
    assert text == "[[0,20],[2,18],[3,18],[3,17.123457]]"
    assert route_distance(decode_path(text), wp, spacing=0.01) < 1e-6


# ------------------------------------------------------------------------------- execution, resume


def test_serial_and_process_pool_give_identical_rows(serial_rows, tmp_path):
    out = tmp_path / "pool.csv"
    summary = run_study(small_study(), out, executor="process", workers=2, progress=False)
    assert summary.ran == 14 and summary.workers == 2
    pool_rows = read_results(out)
    assert comparable(pool_rows) == comparable(serial_rows)
    assert {r["run_id"] for r in serial_rows} == {r.run_id for r in small_study().runs()}


@pytest.mark.parametrize("executor", ["serial", "process"])
def test_a_study_stopped_half_way_resumes_to_exactly_the_full_set(serial_rows, tmp_path, executor):
    out = tmp_path / "rows.csv"
    first = run_study(small_study(), out, executor=executor, workers=2, progress=False, max_runs=6)
    assert (first.ran, first.complete) == (6, False)
    second = run_study(small_study(), out, executor=executor, workers=2, progress=False)
    assert (second.already_done, second.ran, second.complete) == (6, 8, True)
    third = run_study(small_study(), out, executor=executor, workers=2, progress=False)
    assert third.ran == 0
    lines = out.read_text().splitlines()
    assert lines[0] == ",".join(COLUMNS) and len(lines) == 15
    assert comparable(read_results(out)) == comparable(serial_rows)


def test_a_partially_written_last_line_is_dropped_and_redone(serial_rows, tmp_path):
    out = tmp_path / "rows.csv"
    run_study(small_study(), out, executor="serial", progress=False, max_runs=5)
    data = out.read_bytes()
    cut = data.rfind(b"\n", 0, len(data) - 1) + 40  # 40 bytes into the 5th row: a killed write
    out.write_bytes(data[:cut])
    assert len(read_results(out)) == 4  # a reader ignores the partial line
    summary = run_study(small_study(), out, executor="serial", progress=False)
    assert (summary.already_done, summary.ran) == (4, 10)
    with out.open(newline="") as f:
        records = list(csv.reader(f))
    assert len(records) == 15 and all(len(r) == len(COLUMNS) for r in records)
    assert len({r[0] for r in records[1:]}) == 14
    assert comparable(read_results(out)) == comparable(serial_rows)


def test_a_results_file_is_locked_and_checked(tmp_path):
    out = tmp_path / "rows.csv"
    with ResultsFile(out), pytest.raises(ScenarioError, match="another running study"):
        ResultsFile(out).__enter__()
    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    with pytest.raises(ScenarioError, match="other columns"):
        run_study(small_study(), other, executor="serial", progress=False)


def test_bad_executor_options_are_scenario_errors(tmp_path):
    with pytest.raises(ScenarioError, match="executor"):
        run_study(small_study(), tmp_path / "x.csv", executor="threads")
    with pytest.raises(ScenarioError, match="workers"):
        run_study(small_study(), tmp_path / "x.csv", workers=0)


@pytest.mark.slow  # starts a Dask LocalCluster (about 45 s on 2 cores)
def test_dask_local_cluster_matches_serial(serial_rows, tmp_path):
    """``--local-cluster 2``: a real scheduler and two worker processes (a few seconds to start)."""
    pytest.importorskip("dask.distributed")
    out = tmp_path / "dask.csv"
    summary = run_study(small_study(), out, executor="dask", workers=2, progress=False)
    assert (summary.ran, summary.executor) == (14, "dask")
    assert comparable(read_results(out)) == comparable(serial_rows)


def test_refine_absent_is_a_status_not_a_crash(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "skyroute.refine.pipeline", None)  # import now raises ImportError
    study = small_study(variants=(base_variant(BASE),), seeds=(0,), refine=(True,))
    out = tmp_path / "r.csv"
    run_study(study, out, executor="serial", progress=False)
    (row,) = read_results(out)
    assert row["status"] == "SUCCESS" and row["refine_status"] == "UNAVAILABLE" and row["refine"] is True


def test_refine_on_and_off_in_one_study(tmp_path):
    pytest.importorskip("skyroute.refine.pipeline")
    # Resample and QP smoothing only: the NLP is the refine suite's business and takes seconds.
    study = small_study(variants=(base_variant(BASE),), seeds=(0,), refine=(False, True),
                        refine_options={"stages": ["resample", "smooth"]})
    out = tmp_path / "r.csv"
    run_study(study, out, executor="serial", progress=False)
    rows = {r["refine"]: r for r in read_results(out)}
    assert rows[False]["refine_status"] is None and rows[False]["total"] == rows[True]["total"]
    on = rows[True]
    assert on["refine_status"] not in (None, "UNAVAILABLE", "SKIPPED")
    if on["refined_path"]:
        assert on["refined_length"] > 0 and math.isfinite(on["refined_total"])


# ------------------------------------------------------------------------------------- analyses


def hand_row(variant, kind, path, *, term=None, factor=None, w=0.2, status="SUCCESS", seed=0, total=1.0):
    row = dict.fromkeys(COLUMNS)
    row.update(scenario="s", planner="lattice", seed=seed, refine=False, variant=variant, variant_kind=kind,
               variant_term=term, variant_factor=factor, status=status, resolution=1.0, total=total,
               path=encode_path(np.asarray(path, float)) if path is not None else None,
               **{f"w_{t}": w for t in TERMS})
    return row


STRAIGHT = [[0, 0], [10, 0]]


def offset(dy):
    return [[0, 0], [5, dy], [10, 0]]


def test_stability_interval_on_a_hand_made_case():
    rows = [
        hand_row("base", "base", STRAIGHT, w=0.2),
        # threat: kept at x0.5 (0.4 m away, under one cell) and x2; changed at x0.25 (3 m) and x4 (2 m).
        hand_row("t0.25", "oat", offset(3.0), term="threat", factor=0.25, w=0.06),
        hand_row("t0.5", "oat", offset(0.4), term="threat", factor=0.5, w=0.11),
        hand_row("t2", "oat", offset(-0.9), term="threat", factor=2.0, w=0.33),
        hand_row("t4", "oat", offset(-2.0), term="threat", factor=4.0, w=0.5),
        # length: never changes, so the interval is open on both sides at the tested extremes.
        hand_row("l0.5", "oat", STRAIGHT, term="length", factor=0.5, w=0.11),
        hand_row("l2", "oat", STRAIGHT, term="length", factor=2.0, w=0.33),
        # turn: a run without a path counts as a changed route.
        hand_row("u0.5", "oat", None, term="turn", factor=0.5, status="NO_PATH", w=0.11),
    ]
    got = {s.term: s for s in stability_intervals(rows)}
    assert set(got) == {"threat", "length", "turn"}
    t = got["threat"]
    assert (t.factor_low, t.changed_low, t.factor_high, t.changed_high) == (0.5, 0.25, 2.0, 4.0)
    assert (t.weight_low, t.base_weight, t.weight_high, t.threshold) == (0.11, 0.2, 0.33, 1.0)
    ln = got["length"]
    assert (ln.factor_low, ln.changed_low, ln.factor_high, ln.changed_high) == (0.5, None, 2.0, None)
    u = got["turn"]
    assert (u.factor_low, u.changed_low, u.weight_low) == (1.0, 0.5, 0.2)
    # A tighter threshold moves the threat interval's ends inwards.
    tight = {s.term: s for s in stability_intervals(rows, threshold=0.3)}["threat"]
    assert (tight.factor_low, tight.changed_low, tight.factor_high, tight.changed_high) == (1.0, 0.5, 1.0, 2.0)


def test_route_distances_hausdorff_and_frechet():
    assert route_distance(STRAIGHT, [[0, 1.5], [10, 1.5]]) == pytest.approx(1.5)
    assert route_distance(STRAIGHT, offset(2.0), spacing=0.01) == pytest.approx(2.0, abs=0.01)
    back_and_forth = [[0, 0], [10, 0], [0, 0], [10, 0]]
    # Same points, so Hausdorff is 0; walked in step, the straight route must wait half-way: 5 m.
    assert route_distance(STRAIGHT, back_and_forth, spacing=0.1) == pytest.approx(0.0, abs=1e-9)
    assert route_distance(STRAIGHT, back_and_forth, metric="frechet", spacing=0.1) == pytest.approx(5.0, abs=0.05)
    assert route_distance(STRAIGHT, [[0, 0.5], [10, 0.5]], metric="frechet") == pytest.approx(0.5)
    with pytest.raises(ScenarioError, match="metric"):
        route_distance(STRAIGHT, STRAIGHT, metric="dtw")


def test_monte_carlo_statistics_per_planner():
    rows = [hand_row("base", "base", STRAIGHT, seed=s, total=v) for s, v in enumerate([1.0, 2.0, 3.0])]
    rows.append(hand_row("base", "base", None, seed=3, status="NO_PATH", total=None))
    rows.append(hand_row("oat", "oat", STRAIGHT, term="length", factor=2.0, total=100.0))
    (stats,) = monte_carlo_stats(rows)
    assert (stats["scenario"], stats["planner"], stats["runs"], stats["success"]) == ("s", "lattice", 4, 3)
    assert (stats["mean"], stats["std"], stats["max"], stats["best"]) == (2.0, 1.0, 3.0, 1.0)
    (pooled,) = monte_carlo_stats(rows, variant=None)
    assert (pooled["runs"], pooled["max"]) == (5, 100.0)


def test_analyses_of_a_real_study(serial_rows):
    intervals = stability_intervals(serial_rows)
    assert {(s.term, s.seed) for s in intervals} == {(t, s) for t in ("length", "obstacle") for s in (0, 1)}
    for s in intervals:
        assert s.factor_low <= 1.0 <= s.factor_high and s.weight_low <= s.base_weight <= s.weight_high
    (mc,) = monte_carlo_stats(serial_rows)
    assert mc["runs"] == mc["success"] == 2 and mc["std"] == 0.0  # the exact search ignores the seed
    tornado = tornado_data(serial_rows, metric="length")
    assert [e["term"] for e in tornado] and {e["term"] for e in tornado} == {"length", "obstacle"}
    spans = [abs(e["high"] - e["low"]) for e in tornado]
    assert spans == sorted(spans, reverse=True)
    # More weight on length never makes the exact optimum longer.
    length = next(e for e in tornado if e["term"] == "length")
    assert length["high"] <= length["base"] + 1e-9 <= length["low"] + 2e-9


def test_study_figures_are_written(serial_rows, tmp_path):
    from skyroute.viz.study import plot_routes, plot_scatter, plot_tornado

    data = plot_tornado(serial_rows, tmp_path / "tornado.png", metric="route_distance")
    assert {e["term"] for e in data} == {"length", "obstacle"}
    plot_scatter(serial_rows, tmp_path / "scatter.png", y="length")
    plot_routes(serial_rows, skyroute.load_scenario(PAPER_2D), tmp_path / "routes.png")
    for name in ("tornado.png", "scatter.png", "routes.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# ------------------------------------------------------------------------------------------ slow


def study_200() -> Study:
    """The issue's 200-run study: paper_2d at its default resolution, 50 weight variants x 4 seeds."""
    variants = (base_variant(BASE), *one_at_a_time(BASE, [0.5, 0.8, 1.25, 2.0]), *dirichlet(BASE, 21, 50.0, seed=0))
    return Study(scenarios=(PAPER_2D,), variants=variants, planners=("lattice",), seeds=(0, 1, 2, 3),
                 name="paper-2d-200")


@pytest.mark.slow
def test_200_run_study_on_a_local_cluster_of_2_killed_half_way_and_resumed(tmp_path):
    pytest.importorskip("dask.distributed")
    study = study_200()
    assert study.n_runs == 200
    out = tmp_path / "rows.csv"
    first = run_study(study, out, executor="dask", workers=2, progress=False, max_runs=100)
    data = out.read_bytes()
    out.write_bytes(data[: data.rfind(b"\n", 0, len(data) - 1) + 25])  # killed mid-write
    second = run_study(study, out, executor="dask", workers=2, progress=False)
    assert first.ran == 100 and second.already_done == 99 and second.ran == 101
    rows = read_results(out)
    assert len(out.read_text().splitlines()) == 201
    assert sorted(r["run_id"] for r in rows) == sorted(r.run_id for r in study.runs())
    assert all(r["status"] == "SUCCESS" for r in rows)
