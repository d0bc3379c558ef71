"""AHP solver, judgment validation, repair, group judgments and judgments files (issue 3)."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest
from conftest import EXAMPLES, write
from hypothesis import given, settings
from hypothesis import strategies as st

from skyroute.core.terms import TERMS, Weights
from skyroute.errors import InconsistentJudgmentsError, ScenarioError
from skyroute.weights import (
    SAATY_SCALE,
    InconsistentJudgmentsWarning,
    JudgmentChange,
    JudgmentMatrix,
    JudgmentScaleWarning,
    aggregate_judgments,
    aggregate_priorities,
    load_judgments,
    solve_ahp,
    suggest_repair,
    weights_from_file,
)

# formulas.md §1.5: groups G1 = {length, turn, obstacle, no_fly}, G2 = {altitude}, G3 = {threat, attack}.
GROUP = {"length": 1, "turn": 1, "obstacle": 1, "no_fly": 1, "altitude": 2, "threat": 3, "attack": 3}
GROUP_SCORE = {(1, 1): 0.5, (2, 2): 0.5, (3, 3): 0.5, (1, 2): 0.7, (1, 3): 0.8, (2, 3): 0.6}
# Perron vector and row geometric means of that matrix, computed with mpmath at 40 digits.
REFERENCE_EIGENVECTOR = (0.203136448081765, 0.083889446705607, 0.0517823804836673)
REFERENCE_GEOMETRIC = (0.203162916125935, 0.0838105180066444, 0.0517689087448078)
REFERENCE_LAMBDA = 7.0029130268975126


def group_scores() -> dict[str, float]:
    scores = {}
    for i, a in enumerate(TERMS):
        for b in TERMS[i + 1 :]:
            ga, gb = GROUP[a], GROUP[b]
            scores[f"{a}/{b}"] = GROUP_SCORE[(ga, gb)] if ga <= gb else 1 - GROUP_SCORE[(gb, ga)]
    return scores


def by_group(values: tuple[float, float, float]) -> np.ndarray:
    return np.array([values[GROUP[t] - 1] for t in TERMS])


def names(n: int) -> tuple[str, ...]:
    return tuple(f"c{i}" for i in range(n))


def planted(i: str, j: str, value: float) -> tuple[JudgmentMatrix, np.ndarray]:
    """Consistent matrix of weights (8, 4, 4, 2, 2, 1, 1) (ratios on the scale) with a[i, j] = value."""
    w = np.array([8, 4, 4, 2, 2, 1, 1.0]) / 22
    a = np.outer(w, 1 / w)
    ii, jj = TERMS.index(i), TERMS.index(j)
    a[ii, jj], a[jj, ii] = value, 1 / value
    return JudgmentMatrix(a), w


# --- exact references ---------------------------------------------------------------------------


@settings(derandomize=True, deadline=None)
@given(
    raw=st.integers(3, 10).flatmap(lambda n: st.lists(st.floats(1 / 3, 3), min_size=n, max_size=n)),
    method=st.sampled_from(["eigenvector", "geometric_mean"]),
)
def test_consistent_matrix_returns_its_weights(raw, method):
    w = np.array(raw) / sum(raw)  # ratios within [1/9, 9], on the scale
    result = solve_ahp(JudgmentMatrix(np.outer(w, 1 / w), names(len(w))), method=method)
    np.testing.assert_allclose(result.weights, w, rtol=0, atol=1e-12)
    assert result.cr == pytest.approx(0, abs=1e-12)
    assert result.lambda_max == pytest.approx(len(w), abs=1e-10)
    assert result.consistent and result.method == method


def test_formulas_reference_example():
    result = solve_ahp(JudgmentMatrix.from_scores(group_scores()))
    np.testing.assert_array_equal(
        result.weights.round(4), [0.2031, 0.2031, 0.0839, 0.0518, 0.2031, 0.2031, 0.0518]
    )
    assert round(result.lambda_max, 4) == 7.0029
    assert round(result.cr, 4) == 0.0004
    # and beyond the printed digits
    np.testing.assert_allclose(result.weights, by_group(REFERENCE_EIGENVECTOR), rtol=0, atol=1e-12)
    assert result.lambda_max == pytest.approx(REFERENCE_LAMBDA, abs=1e-12)
    assert result.ci == pytest.approx((REFERENCE_LAMBDA - 7) / 6, abs=1e-12)
    assert result.cr == pytest.approx((REFERENCE_LAMBDA - 7) / 6 / 1.32, abs=1e-12)


def test_geometric_mean_reference():
    result = solve_ahp(JudgmentMatrix.from_scores(group_scores()), method="geometric_mean")
    np.testing.assert_allclose(result.weights, by_group(REFERENCE_GEOMETRIC), rtol=0, atol=1e-12)
    assert result.lambda_max == pytest.approx(REFERENCE_LAMBDA, abs=1e-12)  # a property of the matrix


def test_paper_default_is_the_solved_paper_file():
    report = weights_from_file(EXAMPLES / "judgments_paper.toml")
    assert report.consistent and report.aggregation is None and report.experts == ()
    np.testing.assert_allclose(report.weights, by_group(REFERENCE_EIGENVECTOR), rtol=0, atol=1e-12)
    # PAPER_DEFAULT (core/terms.py) stores the exact eigenvector to 10 digits.
    np.testing.assert_allclose(
        report.as_weights().as_array(), Weights.paper_default().as_array(), rtol=0, atol=1e-9
    )


def test_agrees_with_ahpy():
    ahpy = pytest.importorskip("ahpy")
    # ahpy's Saaty table is from Saaty (2005), not the classic one skyroute uses, so compare CI = CR * RI.
    ahpy_ri = {3: 0.52, 4: 0.89, 5: 1.11, 6: 1.25, 7: 1.35, 8: 1.40, 9: 1.45, 10: 1.49}
    rng = np.random.default_rng(20240601)
    for _ in range(20):
        n = int(rng.integers(3, 11))
        c = names(n)
        a = np.ones((n, n))
        for i, j in itertools.combinations(range(n), 2):
            a[i, j] = SAATY_SCALE[rng.integers(len(SAATY_SCALE))]
            a[j, i] = 1 / a[i, j]
        ours = solve_ahp(JudgmentMatrix(a, c), on_inconsistent="accept")
        comparisons = {(c[i], c[j]): a[i, j] for i, j in itertools.combinations(range(n), 2)}
        # ahpy squares the matrix repeatedly (a power method) and rounds weights and CR to `precision`
        # decimals (default 4, i.e. 5e-5 off); at precision 10 it agrees to the rounding.
        theirs = ahpy.Compare("m", comparisons, precision=10, random_index="saaty")
        np.testing.assert_allclose(ours.weights, [theirs.local_weights[k] for k in c], rtol=0, atol=1e-9)
        assert ours.ci == pytest.approx(theirs.consistency_ratio * ahpy_ri[n], abs=1e-9)


@pytest.mark.parametrize("n", [1, 2])
def test_one_or_two_criteria_are_always_consistent(n):
    a = np.array([[1.0]]) if n == 1 else np.array([[1, 9], [1 / 9, 1]])
    result = solve_ahp(JudgmentMatrix(a, names(n)))
    assert (result.ci, result.cr, result.consistent) == (0.0, 0.0, True)
    np.testing.assert_allclose(result.weights, [1.0] if n == 1 else [0.9, 0.1], atol=1e-15)


# --- inconsistency and repair -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("i", "j", "bad"), [("length", "threat", 1 / 9), ("turn", "attack", 1 / 5), ("altitude", "no_fly", 1 / 9)]
)
def test_planted_judgment_is_named_and_repaired(i, j, bad):
    matrix, w = planted(i, j, bad)
    with pytest.raises(InconsistentJudgmentsError, match=f"judgment {i}/{j} = ") as caught:
        solve_ahp(matrix)
    assert caught.value.cr >= 0.1
    true = w[TERMS.index(i)] / w[TERMS.index(j)]
    assert caught.value.worst == [(i, j, pytest.approx(bad), pytest.approx(true))]  # the rest imply it
    assert str(caught.value).endswith(
        f"(fitted {true:.2g}); CR = {caught.value.cr:.2g} >= 0.1; revise it or call suggest_repair()"
    )

    repair = suggest_repair(matrix)
    assert repair.changes == (JudgmentChange(i, j, pytest.approx(bad), pytest.approx(true)),)
    assert repair.consistent and repair.cr < 0.1 <= repair.cr_before
    assert solve_ahp(repair.matrix).cr == pytest.approx(repair.cr)
    np.testing.assert_allclose(solve_ahp(repair.matrix).weights, w, atol=1e-12)


def test_on_inconsistent_warn_and_accept():
    matrix, _ = planted("length", "threat", 1 / 9)
    with pytest.warns(InconsistentJudgmentsWarning, match="length/threat"):
        result = solve_ahp(matrix, on_inconsistent="warn")
    assert not result.consistent and result.cr >= 0.1
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not solve_ahp(matrix, on_inconsistent="accept").consistent
    assert solve_ahp(matrix, cr_threshold=0.5).consistent


def test_repair_of_consistent_matrix_changes_nothing():
    matrix = JudgmentMatrix.from_scores(group_scores())
    repair = suggest_repair(matrix)
    assert repair.changes == () and repair.consistent and repair.matrix is matrix


def test_repair_of_random_judgments_reaches_the_threshold():
    rng = np.random.default_rng(7)
    a = np.ones((6, 6))
    for i, j in itertools.combinations(range(6), 2):
        a[i, j] = SAATY_SCALE[rng.integers(len(SAATY_SCALE))]
        a[j, i] = 1 / a[i, j]
    matrix = JudgmentMatrix(a, names(6))
    repair = suggest_repair(matrix)
    assert repair.cr_before >= 0.1 > repair.cr and repair.consistent
    for change in repair.changes:
        assert change.new in SAATY_SCALE and matrix[change.i, change.j] == change.old
        assert repair.matrix[change.i, change.j] == change.new


# --- validation -----------------------------------------------------------------------------------


def seven(**entries) -> np.ndarray:
    a = np.ones((7, 7))
    for key, value in entries.items():
        i, j = (int(k) for k in key[1:])
        a[i, j] = value
    return a


@pytest.mark.parametrize(
    ("values", "field", "message"),
    [
        (seven(a01=3, a10=3), "matrix[1][0]", "not the reciprocal"),
        (seven(a01=0, a10=1), "matrix[0][1]", "finite number > 0"),
        (seven(a02=-2, a20=-0.5), "matrix[0][2]", "finite number > 0"),
        (seven(a03=np.nan), "matrix[0][3]", "finite number > 0"),
        (seven(a44=2), "matrix[4][4]", "compared with itself"),
        (np.ones((6, 6)), "matrix", r"need \(7, 7\)"),
        (np.ones((7, 6)), "matrix", r"need \(7, 7\)"),
    ],
)
def test_bad_matrix_is_rejected_naming_the_entry(values, field, message):
    with pytest.raises(ScenarioError, match=message) as caught:
        JudgmentMatrix(values)
    assert caught.value.field == field


def test_scale_warns_or_fails_in_strict_mode():
    values = seven(a05=12, a50=1 / 12)
    with pytest.warns(JudgmentScaleWarning, match=r"matrix\[0\]\[5\].*length/no_fly = 12"):
        JudgmentMatrix(values)
    with pytest.raises(ScenarioError, match="outside Saaty's 1/9..9 scale") as caught:
        JudgmentMatrix(values, strict=True)
    assert caught.value.field == "matrix[0][5]"


def test_typed_reciprocals_are_accepted_and_made_exact():
    matrix = JudgmentMatrix([[1, 3, 8], [0.33, 1, 2], [0.13, 0.5, 1]], ("a", "b", "c"))
    assert matrix["b", "a"] == 1 / 3 and matrix["c", "a"] == 1 / 8 and matrix["a", "b"] == 3
    assert not matrix.values.flags.writeable


def test_upper_triangle_constructor():
    judgments = {"a/b": 2, "c/a": "1/4", "b/c": 2}  # either orientation, fraction strings
    matrix = JudgmentMatrix.from_upper_triangle(judgments, ("a", "b", "c"))
    assert matrix.upper_triangle() == {"a/b": 2.0, "a/c": 4.0, "b/c": 2.0}
    np.testing.assert_allclose(solve_ahp(matrix).weights, np.array([4, 2, 1]) / 7, atol=1e-14)


@pytest.mark.parametrize(
    ("judgments", "field", "message"),
    [
        ({"a/b": 2, "a/x": 1, "b/c": 1}, 'judgments."a/x"', "unknown criterion 'x'"),
        ({"a/b": 2, "b/c": 1}, "judgments", '"a/c"'),
        ({"a/b": 2, "b/a": 0.5, "a/c": 1, "b/c": 1}, 'judgments."b/a"', 'repeats the pair of "a/b"'),
        ({"a/a": 1, "a/b": 2, "a/c": 1, "b/c": 1}, 'judgments."a/a"', "itself"),
        ({"a/b": 0, "a/c": 1, "b/c": 1}, 'judgments."a/b"', "> 0"),
        ({"a/b": "two", "a/c": 1, "b/c": 1}, 'judgments."a/b"', "fraction"),
        ({"ab": 2, "a/c": 1, "b/c": 1}, 'judgments."ab"', '"a/b"'),
    ],
)
def test_bad_upper_triangle(judgments, field, message):
    with pytest.raises(ScenarioError, match=message) as caught:
        JudgmentMatrix.from_upper_triangle(judgments, ("a", "b", "c"))
    assert caught.value.field == field


def test_scores_convert_and_clip():
    matrix = JudgmentMatrix.from_scores({"a/b": 0.8, "a/c": 0.95, "c/b": 0.0, "b/a": 0.2}, ("a", "b", "c"))
    assert matrix["a", "b"] == pytest.approx(4) and matrix["b", "a"] == pytest.approx(0.25)
    assert matrix["a", "c"] == 9 and matrix["c", "b"] == 1 / 9  # s/(1 - s) clipped to the scale


@pytest.mark.parametrize(
    ("scores", "field", "message"),
    [
        ({"a/b": 0.7, "b/a": 0.4, "a/c": 0.5, "b/c": 0.5}, 'scores."b/a"', "sum to 1.1"),
        ({"a/b": 1.2, "a/c": 0.5, "b/c": 0.5}, 'scores."a/b"', r"\[0, 1\]"),
        ({"a/a": 0.6, "a/b": 0.5, "a/c": 0.5, "b/c": 0.5}, 'scores."a/a"', "0.5 against itself"),
        ({"a/b": 0.5, "a/q": 0.5, "b/c": 0.5}, 'scores."a/q"', "unknown criterion 'q'"),
        ({"a/b": 0.5, "b/c": 0.5}, "scores", '"a/c"'),
    ],
)
def test_bad_scores(scores, field, message):
    with pytest.raises(ScenarioError, match=message) as caught:
        JudgmentMatrix.from_scores(scores, ("a", "b", "c"))
    assert caught.value.field == field


def test_bad_options_and_criteria():
    matrix = JudgmentMatrix.from_scores(group_scores())
    for kwargs, field in [
        ({"method": "power"}, "method"),
        ({"on_inconsistent": "ignore"}, "on_inconsistent"),
        ({"cr_threshold": 0}, "cr_threshold"),
    ]:
        with pytest.raises(ScenarioError) as caught:
            solve_ahp(matrix, **kwargs)
        assert caught.value.field == field
    for criteria in [("a", "a"), ("a/b", "c"), tuple(f"c{i}" for i in range(16))]:
        with pytest.raises(ScenarioError) as caught:
            JudgmentMatrix(np.ones((len(criteria),) * 2), criteria)
        assert caught.value.field == "criteria"
    with pytest.raises(ScenarioError, match="not the cost terms"):
        solve_ahp(JudgmentMatrix(np.ones((3, 3)), ("a", "b", "c"))).as_weights()
    shuffled = TERMS[::-1]
    w = solve_ahp(JudgmentMatrix(np.outer(np.arange(1.0, 8), 1 / np.arange(1.0, 8)), shuffled)).as_weights()
    assert w.length == pytest.approx(7 / 28) and w.attack == pytest.approx(1 / 28)


# --- groups ---------------------------------------------------------------------------------------

ABC = ("a", "b", "c")
EXPERT_A = {"a/b": 2, "a/c": 4, "b/c": 2}  # weights (4, 2, 1) / 7
EXPERT_B = {"a/b": 8, "a/c": 4, "b/c": "1/2"}  # weights (8, 1, 2) / 11


def test_aggregation_of_judgments_and_priorities():
    ma, mb = (JudgmentMatrix.from_upper_triangle(j, ABC) for j in (EXPERT_A, EXPERT_B))
    aij = aggregate_judgments([ma, mb])
    assert aij.upper_triangle() == pytest.approx(
        {"a/b": 4, "a/c": 4, "b/c": 1}
    )  # sqrt(2*8), sqrt(4*4), sqrt(2/2)
    np.testing.assert_allclose(solve_ahp(aij).weights, np.array([4, 1, 1]) / 6, atol=1e-14)

    # weights 3:1 give a_ab = 2^(3/4) 8^(1/4) = 2^1.5 and a_bc = 2^(3/4) 2^(-1/4) = 2^0.5: w ~ (4, sqrt 2, 1)
    weighted = aggregate_judgments([ma, mb], expert_weights=[3, 1])
    assert weighted["a", "b"] == pytest.approx(2**1.5) and weighted["b", "c"] == pytest.approx(2**0.5)
    expected = np.array([4, math.sqrt(2), 1]) / (5 + math.sqrt(2))
    np.testing.assert_allclose(solve_ahp(weighted).weights, expected, atol=1e-14)

    # AIP: sqrt((4/7)(8/11)) : sqrt((2/7)(1/11)) : sqrt((1/7)(2/11)) = 4 : 1 : 1
    aip = aggregate_priorities([solve_ahp(ma), solve_ahp(mb)])
    np.testing.assert_allclose(aip.weights, np.array([4, 1, 1]) / 6, atol=1e-14)
    assert aip.consistent and aip.expert_cr == pytest.approx((0, 0), abs=1e-12)
    aip = aggregate_priorities([solve_ahp(ma), solve_ahp(mb)], expert_weights=[3, 1])
    np.testing.assert_allclose(aip.weights, expected, atol=1e-14)

    with pytest.raises(ScenarioError) as caught:
        aggregate_judgments([ma, JudgmentMatrix(np.ones((3, 3)), ("a", "b", "x"))])
    assert caught.value.field == "matrices[1]"


def test_aip_and_aij_differ_on_inconsistent_experts():
    # On 3 x 3 matrices the eigenvector equals the row geometric mean, and then AIP = AIJ; take 4 x 4.
    abcd = ("a", "b", "c", "d")
    ma = JudgmentMatrix.from_upper_triangle(
        {"a/b": 2, "a/c": 2, "a/d": 9, "b/c": 2, "b/d": 1, "c/d": 3}, abcd
    )
    mb = JudgmentMatrix.from_upper_triangle(
        {"a/b": "1/3", "a/c": 5, "a/d": 1, "b/c": 3, "b/d": 4, "c/d": 2}, abcd
    )
    aij = aggregate_judgments([ma, mb])
    assert aij["a", "b"] == pytest.approx(math.sqrt(2 / 3)) and aij["a", "d"] == pytest.approx(3)
    assert aij["d", "b"] == pytest.approx(1 / 2)
    ra, rb = solve_ahp(ma, on_inconsistent="accept"), solve_ahp(mb, on_inconsistent="accept")
    aip = aggregate_priorities([ra, rb])
    g = np.sqrt(ra.weights * rb.weights)
    np.testing.assert_allclose(aip.weights, g / g.sum(), atol=1e-15)
    assert aip.expert_cr == (ra.cr, rb.cr) and not aip.consistent
    assert np.abs(aip.weights - solve_ahp(aij, on_inconsistent="accept").weights).max() > 1e-3


# --- files ----------------------------------------------------------------------------------------


def test_example_files_load():
    for name in ("paper", "experts", "inconsistent"):
        assert load_judgments(EXAMPLES / f"judgments_{name}.toml").criteria == TERMS
    experts = load_judgments(EXAMPLES / "judgments_experts.toml")
    assert experts.group and [e.name for e in experts.experts] == [
        "mission planner",
        "pilot",
        "safety officer",
    ]
    assert [e.weight for e in experts.experts] == [2, 1, 1]


def test_experts_file_report():
    report = weights_from_file(EXAMPLES / "judgments_experts.toml")
    d = report.to_dict()
    assert set(d) >= {"criteria", "weights", "lambda_max", "ci", "cr", "consistent", "repair", "experts"}
    assert d["consistent"] and d["repair"] == [] and sum(d["weights"].values()) == pytest.approx(1)
    assert [e["name"] for e in d["experts"]] == ["mission planner", "pilot", "safety officer"]
    assert all(e["cr"] < 0.1 and e["repair"] == [] for e in d["experts"])
    judgments = load_judgments(EXAMPLES / "judgments_experts.toml")
    expected = solve_ahp(aggregate_judgments([e.matrix for e in judgments.experts], expert_weights=[2, 1, 1]))
    np.testing.assert_allclose(report.weights, expected.weights, atol=1e-15)
    aip = weights_from_file(EXAMPLES / "judgments_experts.toml", aggregation="aip")
    assert aip.aggregation == "aip" and aip.cr == max(e["cr"] for e in d["experts"])


def test_inconsistent_file_names_file_and_judgment(tmp_path):
    path = EXAMPLES / "judgments_inconsistent.toml"
    with pytest.raises(
        InconsistentJudgmentsError, match=r"judgments_inconsistent\.toml: judgment length/threat = 1/5"
    ):
        weights_from_file(path)
    report = weights_from_file(path, on_inconsistent="accept")
    assert not report.consistent and report.cr >= 0.1
    assert report.to_dict()["repair"] == [
        {"expert": None, "i": "length", "j": "threat", "old": 0.2, "new": 4.0}
    ]
    assert report.repaired_cr < 0.1

    # in a group, the inconsistent expert's own judgments are what can be revised
    body = path.read_text().split("[judgments]")[1]
    group = write(
        tmp_path,
        f'[[experts]]\nname = "sloppy"\n[experts.judgments]{body}\n'
        f'[[experts]]\nname = "careful"\n[experts.judgments]{body.replace(chr(34) + "1/5" + chr(34), "4")}',
        "j.toml",
    )
    report = weights_from_file(group, aggregation="aip", on_inconsistent="accept")
    assert [(c.expert, c.i, c.j) for c in report.repair] == [("sloppy", "length", "threat")]
    with pytest.raises(InconsistentJudgmentsError, match="expert 'sloppy': judgment length/threat"):
        weights_from_file(group, aggregation="aip")


@pytest.mark.parametrize(
    ("text", "field", "message"),
    [
        ('criteria = ["a", "b"]\n[judgments]\n"a/b" = \n', "line 3, column 9", "not valid TOML"),
        ('criteria = ["a", "b"]\njudgement = 1\n', "judgement", "unknown key"),
        (
            'criteria = ["a", "b"]\nmatrix = [[1, 2], ["1/2", 1]]\n[scores]\n"a/b" = 0.5\n',
            "matrix",
            "exactly one",
        ),
        ('criteria = ["a", "b"]\n', None, "exactly one"),
        ('criteria = ["a", "a"]\nmatrix = [[1]]\n', "criteria", "duplicate"),
        ('criteria = ["a", "b"]\nmatrix = [[1, 2], [1]]\n', "matrix[1]", "2 numbers"),
        ('criteria = ["a", "b"]\nmatrix = [[1, 2], [2, 1]]\n', "matrix[1][0]", "reciprocal"),
        ('criteria = ["a", "b", "c"]\n[judgments]\n"a/b" = 1\n"a/c" = 1\n', "judgments", '"b/c"'),
        ('criteria = ["a", "b"]\n[scores]\n"a/b" = 0.6\n"b/a" = 0.6\n', 'scores."b/a"', "sum to 1.2"),
        (
            'criteria = ["a", "b"]\naggregation = "aip"\nmatrix = [[1, 2], [0.5, 1]]\n',
            "aggregation",
            "experts",
        ),
        (
            'criteria = ["a", "b"]\n[[experts]]\n[experts.judgments]\n"a/b" = 2\n[[experts]]\n[experts.judgments]\n'
            '"a/z" = 2\n',
            'experts[1].judgments."a/z"',
            "unknown criterion 'z'",
        ),
        (
            'criteria = ["a", "b"]\n[[experts]]\nname = "x"\nmatrix = [[1, 2], [0.5, 1]]\n[experts.scores]\n"a/b" = 0.5\n',
            "experts[0].matrix",
            "exactly one",
        ),
        (
            'criteria = ["a", "b"]\n[[experts]]\nname = "x"\nmatrix = [[1, 2], [0.5, 1]]\n[[experts]]\nname = "x"\n'
            "matrix = [[1, 2], [0.5, 1]]\n",
            "experts[1].name",
            "twice",
        ),
        (
            'criteria = ["a", "b"]\n[[experts]]\nweight = 0\nmatrix = [[1, 2], [0.5, 1]]\n',
            "experts[0].weight",
            "> 0",
        ),
    ],
)
def test_bad_file_names_file_and_field(tmp_path, text, field, message):
    path = write(tmp_path, text, "j.toml")
    with pytest.raises(ScenarioError, match=message) as caught:
        load_judgments(path)
    assert caught.value.field == field and caught.value.source == str(path)
    assert str(caught.value).startswith(f"{path}: ")


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read") as caught:
        load_judgments(tmp_path / "nope.toml")
    assert caught.value.source == str(tmp_path / "nope.toml")


def test_scale_warning_names_file(tmp_path):
    path = write(tmp_path, 'criteria = ["a", "b"]\n[[experts]]\n[experts.judgments]\n"a/b" = 12\n', "j.toml")
    with pytest.warns(JudgmentScaleWarning, match=r'j\.toml: experts\[0\]\.judgments\."a/b": a/b = 12'):
        load_judgments(path)


def test_importing_weights_does_not_load_cvxpy():
    code = "import sys, skyroute.core, skyroute.weights; sys.exit('cvxpy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
