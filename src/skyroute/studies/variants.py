"""Weight variants of a study: the base, one-at-a-time scaling, Dirichlet samples, perturbed AHP judgments.

Every generator is deterministic (seeded) and names its variants uniquely; the names enter the
run ids of :mod:`skyroute.studies.runspec`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..checks import integer, number
from ..core.terms import TERMS, Weights
from ..errors import ScenarioError
from ..weights.matrix import SAATY_SCALE, JudgmentMatrix, scale_index
from ..weights.priorities import solve_ahp

log = logging.getLogger(__name__)

_SAATY_MIN, _SAATY_MAX = SAATY_SCALE[0], SAATY_SCALE[-1]
# Samples a generator may draw: each becomes runs, so more is a typo rather than a study.
MAX_VARIANTS = 100_000



@dataclass(frozen=True)
class Variant:
    """A named set of weights and where it came from.

    Attributes
    ----------
    name : unique within a study; enters the run_id
    weights : Weights
    kind : "base", "oat", "dirichlet", "judgments", "judgments_noise" or "explicit"
    term : the scaled weight (oat) or the moved judgment ``"a/b"`` (judgments)
    factor : the scale factor (oat) or the signed number of Saaty steps (judgments)
    cr : consistency ratio of the judgments behind AHP variants
    """

    name: str
    weights: Weights
    kind: str = "explicit"
    term: str | None = None
    factor: float | None = None
    cr: float | None = None


def base_variant(weights: Weights, *, cr: float | None = None) -> Variant:
    """The reference variant every other one is compared with (named ``base``)."""
    return Variant("base", weights, "base", cr=cr)


def one_at_a_time(base: Weights, factors: Iterable[float], terms: Iterable[str] = TERMS) -> tuple[Variant, ...]:
    """Each weight of ``terms`` scaled by each factor, the seven then renormalised to sum 1.

    A factor of 1, and any factor on a zero weight, would repeat the base and is skipped. The scaled
    weight becomes ``f w / (1 - w + f w)``; the others keep their ratios.

    Raises
    ------
    ScenarioError
        A negative or non-finite factor, or an unknown term.
    """
    factors = [number(f, f"factors[{i}]", low=0.0) for i, f in enumerate(factors)]
    terms = list(terms)
    for i, t in enumerate(terms):
        if t not in TERMS:
            raise ScenarioError(f"unknown term {t!r}; terms are {list(TERMS)}", field=f"terms[{i}]")
    w0 = base.as_array()
    out = []
    for t in terms:
        k = TERMS.index(t)
        if w0[k] == 0.0:
            log.info("one-at-a-time: weight %s is 0 in the base; scaling it changes nothing, skipped", t)
            continue
        for f in sorted(set(factors)):
            if f == 1.0:
                continue
            w = w0.copy()
            w[k] *= f
            out.append(Variant(f"oat:{t}*{f:g}", Weights.from_array(w), "oat", term=t, factor=f))
    return tuple(out)


def dirichlet(base: Weights, n: int, concentration: float, seed: int) -> tuple[Variant, ...]:
    """``n`` weight vectors drawn from Dirichlet(concentration * base): mean = base, spread ~ 1/concentration.

    Weights that are 0 in the base stay 0 (a Dirichlet parameter must be positive).
    """
    n = integer(n, "n", low=0, high=MAX_VARIANTS)
    concentration = number(concentration, "concentration", low=0.0, open_low=True)
    seed = integer(seed, "seed", low=0)
    w0 = base.as_array()
    nz = w0 > 0
    samples = np.random.default_rng(seed).dirichlet(concentration * w0[nz], size=n)
    out = []
    for i, s in enumerate(samples):
        w = np.zeros(len(TERMS))
        w[nz] = s
        out.append(Variant(f"dirichlet:{i:03d}", Weights.from_array(w), "dirichlet"))
    return tuple(out)


def stepped_judgments(matrix: JudgmentMatrix, steps: Iterable[int] = (1,)) -> list[tuple[str, int, JudgmentMatrix]]:
    """Each judgment moved, one at a time, ``k`` steps up and down Saaty's scale (1/9, 1/8, ..., 8, 9).

    A judgment between scale values (e.g. 7/3 from match scores) first snaps to the nearest one in
    log space; moves past 1/9 or 9 stop there, and a move that lands back on the judgment is skipped.

    Returns
    -------
    ``[(pair "a/b", signed steps, moved matrix), ...]``
    """
    steps = [integer(k, f"steps[{i}]", low=1) for i, k in enumerate(steps)]
    c = matrix.criteria
    out = []
    for i, j in zip(*np.triu_indices(matrix.n, 1), strict=True):
        a = float(matrix.values[i, j])
        idx = scale_index(a)
        for k in sorted(set(steps)):
            for sign in (-1, 1):
                value = SAATY_SCALE[min(max(idx + sign * k, 0), len(SAATY_SCALE) - 1)]
                if not math.isclose(value, a, rel_tol=1e-12):
                    out.append((f"{c[i]}/{c[j]}", sign * k, matrix.with_judgment(c[i], c[j], value)))
    return out


def judgment_steps(matrix: JudgmentMatrix, steps: Iterable[int] = (1,)) -> tuple[Variant, ...]:
    """Variants from :func:`stepped_judgments`: principal-eigenvector weights, CR recorded (kept even if >= 0.1)."""
    out = []
    for pair, k, moved in stepped_judgments(matrix, steps):
        r = solve_ahp(moved, on_inconsistent="accept")
        out.append(Variant(f"judgments:{pair}{k:+d}", r.as_weights(), "judgments", term=pair, factor=float(k),
                           cr=float(r.cr)))
    return tuple(out)


def noisy_judgments(matrix: JudgmentMatrix, sigma: float, n: int, seed: int) -> list[JudgmentMatrix]:
    """``n`` matrices with every judgment multiplied by ``exp(N(0, sigma^2))``, clipped to [1/9, 9]."""
    sigma = number(sigma, "noise", low=0.0)
    n = integer(n, "n", low=0, high=MAX_VARIANTS)
    seed = integer(seed, "seed", low=0)
    rng = np.random.default_rng(seed)
    iu = np.triu_indices(matrix.n, 1)
    out = []
    for _ in range(n):
        a = np.array(matrix.values)
        a[iu] = np.clip(a[iu] * np.exp(sigma * rng.standard_normal(len(iu[0]))), _SAATY_MIN, _SAATY_MAX)
        a.T[iu] = 1.0 / a[iu]
        out.append(JudgmentMatrix(a, matrix.criteria))
    return out


def judgment_noise(matrix: JudgmentMatrix, sigma: float, n: int, seed: int) -> tuple[Variant, ...]:
    """Variants from :func:`noisy_judgments` (same seed, same variants), CR recorded."""
    out = []
    for s, m in enumerate(noisy_judgments(matrix, sigma, n, seed)):
        r = solve_ahp(m, on_inconsistent="accept")
        out.append(Variant(f"judgments_noise:{s:03d}", r.as_weights(), "judgments_noise", cr=float(r.cr)))
    return tuple(out)

