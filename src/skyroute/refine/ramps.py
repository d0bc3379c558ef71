"""The clearance ramps of the refinement NLP's integrand, with their first and second derivatives in closed form.

At one sample the obstacle and no-fly terms are a function of a few clearances (m): one per corridor
slot, the ground's (over terrain) and the two nearer side walls'. Each clearance gets the ramp
``softplus(1 - c / L)``; each group (obstacles with the ground, no-fly zones) takes the smooth maximum of
its ramps, as CostModel charges the nearest shape of a group; the obstacle group and the walls combine by
:func:`_smax`. CasADi's AD of this composition took 807 instructions for its value, gradient and Hessian
in 2D (three slots and two walls); written out by the chain rule (:func:`ramp_cost`) it takes 508.
"""

from __future__ import annotations

from typing import Any

BETA = 20.0  # sharpness of softplus in the ramps (units of the ramp, which runs 0..1)
P = 8.0  # exponent of a group's smooth max: K equal ramps cost K^(1 / P) of one (1.09 for two, 1.15 for three)
_EPS = 1e-3  # keeps the P-norm differentiable where every ramp of a group is 0


def softplus(ca, x):
    """Smooth max(x, 0) with width 1 / BETA; the fmax/fabs kinks cancel, the sum is smooth."""
    return ca.fmax(x, 0) + ca.log(1 + ca.exp(-BETA * ca.fabs(x))) / BETA


def _ramp(ca, c, length):
    """``softplus(1 - c / length)`` and its first and second derivatives in ``c``."""
    z = 1.0 - c / length
    e = ca.exp(-BETA * ca.fabs(z))
    sigma = ca.if_else(z >= 0, 1.0, e) / (1 + e)  # softplus' (z), computed without overflow
    return ca.fmax(z, 0) + ca.log(1 + e) / BETA, -sigma / length, BETA * e / (1 + e) ** 2 / length**2


def _pmax(ca, n: int, terms: list[tuple[int, Any, Any, Any]]):
    """Smooth max ``(sum v_i^P + eps^P)^(1/P) - eps`` of ramps ``v_i >= 0``, each a function of its own
    clearance ``i`` of ``n``: ``terms`` holds ``(i, v_i, v_i', v_i'')``. Exact where one ramp is nonzero,
    0 where all are. Returns the value, gradient ``(n, 1)`` and Hessian ``(n, n)`` in the clearances.

    A pairwise :func:`_smax` chained over the slots charged 1.5 and 1.9 times one ramp for two and three
    equal ones: the neighbouring pieces of a split shape (a ring's convex cover) sit at nearly the same
    clearance, so the NLP paid turns to get away from a ramp CostModel does not charge.
    """
    m = (sum(v**P for _, v, _, _ in terms) + _EPS**P) ** (1.0 / P)
    g, H = ca.SX(n, 1), ca.SX(n, n)
    a = {}
    for i, v, dv, ddv in terms:
        u = v / m
        a[i] = u ** (P - 1) * dv  # d value / d c_i
        g[i] += a[i]
        H[i, i] += (P - 1) / m * u ** (P - 2) * dv**2 + u ** (P - 1) * ddv
    for i, _, _, _ in terms:
        for j, _, _, _ in terms:
            H[i, j] -= (P - 1) / m * a[i] * a[j]
    return m - _EPS, g, H


def _smax(a, b):
    """Smooth max of two ramps (>= 0): exact where either is 0, between max(a, b) and max + min / 2."""
    return a + b - a * b / (a + b + 1.0 / BETA)


def _smax_chain(ca, A, B):
    """:func:`_smax` of two terms ``(value, gradient, Hessian)`` in the same variables, with its own."""
    (a, ga, Ha), (b, gb, Hb) = A, B
    eps = 1.0 / BETA
    D = a + b + eps
    sa, sb = 1 - b * (b + eps) / D**2, 1 - a * (a + eps) / D**2
    saa, sbb = 2 * b * (b + eps) / D**3, 2 * a * (a + eps) / D**3
    sab = -(2 * a * b + eps * (a + b) + eps**2) / D**3
    cross = ca.mtimes(ga, gb.T)
    H = saa * ca.mtimes(ga, ga.T) + sab * (cross + cross.T) + sbb * ca.mtimes(gb, gb.T) + sa * Ha + sb * Hb
    return _smax(a, b), sa * ga + sb * gb, H


def ramp_cost(ca, c, slot_weights, slots: int, ground: bool, c_obs, c_nf, influence, fence):
    """The ramps' share of the integrand at one sample, with its gradient and Hessian in the clearances.

    ``c``: the clearances (m), ``slots`` of them for the corridor's slots, then the ground's if ``ground``,
    then the nearer x and y walls'. ``slot_weights`` ``(2 slots)``: each slot's weight in the obstacle and
    the no-fly group (1 for its piece's group, 0 for the other and for an empty slot). ``fence``: the
    model's fence parameters (``[4]`` the boundary margin, ``[5]`` 1 when it is on). Returns
    ``(value, gradient (n, 1), Hessian (n, n))``.
    """
    n = c.numel()
    ramps = [_ramp(ca, c[i], influence) for i in range(n - 2)]
    obstacle = [(k, slot_weights[2 * k] * r, slot_weights[2 * k] * d, slot_weights[2 * k] * dd)
                for k, (r, d, dd) in enumerate(ramps[:slots])]
    if ground:
        obstacle.append((slots, *ramps[slots]))
    no_fly = [(k, slot_weights[2 * k + 1] * r, slot_weights[2 * k + 1] * d, slot_weights[2 * k + 1] * dd)
              for k, (r, d, dd) in enumerate(ramps[:slots])]
    walls = []
    for j in range(2):
        r, d, dd = _ramp(ca, c[n - 2 + j], fence[4])
        g, H = ca.SX(n, 1), ca.SX(n, n)
        g[n - 2 + j], H[n - 2 + j, n - 2 + j] = fence[5] * d, fence[5] * dd
        walls.append((fence[5] * r, g, H))
    value, g, H = _smax_chain(ca, _pmax(ca, n, obstacle), _smax_chain(ca, *walls))
    nf, g_nf, H_nf = _pmax(ca, n, no_fly)
    return c_obs * value + c_nf * nf, c_obs * g + c_nf * g_nf, c_obs * H + c_nf * H_nf
