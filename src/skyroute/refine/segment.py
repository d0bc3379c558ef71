"""One segment's share of the refinement NLP: its weighted cost, plane and altitude rows, their derivatives.

The objective and the sampled rows are sums over segments, each depending on the segment's two
waypoints only; :func:`segment_functions` builds them once as small SX functions (value, gradient,
``2 dim x 2 dim`` Lagrangian Hessian block) that the model maps over the segments, and
:func:`block_assembly` adds the blocks into the banded Hessian.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .model import ModelKey

EPS = 1e-12  # squared-length smoothing (scaled units): keeps sqrt differentiable at 0
_BETA = 20.0  # sharpness of softplus in the ramps (units of the ramp, which runs 0..1)


def softplus(ca, x):
    """Smooth max(x, 0) with width 1 / _BETA; the fmax/fabs kinks cancel, the sum is smooth."""
    return ca.fmax(x, 0) + ca.log(1 + ca.exp(-_BETA * ca.fabs(x))) / _BETA


def block_assembly(dim: int, n: int, nx: int):
    """Sparsity of the upper triangle of the waypoint Hessian and the 0/1 matrix that adds the segment
    blocks into its nonzeros: block i (``2 dim`` square, column-major, over waypoints i and i + 1) goes to
    the variables of those waypoints; neighbouring blocks overlap on their shared waypoint. The
    variables are the interior waypoints 1 .. n - 2 (start and goal are parameters), waypoint ``w``
    coordinate ``k`` at ``(w - 1) dim + k``, so the blocks' start and goal rows are dropped."""
    import casadi as ca
    from scipy.sparse import coo_matrix

    q = 2 * dim
    entries: dict[tuple[int, int], list[int]] = {}
    for i in range(n - 1):
        for c in range(q):
            for r in range(c + 1):
                wr, wc = i + r // dim, i + c // dim
                if 1 <= wr <= n - 2 and 1 <= wc <= n - 2:
                    key = ((wr - 1) * dim + r % dim, (wc - 1) * dim + c % dim)
                    entries.setdefault(key, []).append(i * q * q + c * q + r)
    order = sorted(entries, key=lambda rc: (rc[1], rc[0]))  # column-major, as CasADi stores nonzeros
    rows_, cols_ = zip(*order, strict=True)
    sp = ca.Sparsity.triplet(nx, nx, list(rows_), list(cols_))
    ii = [k for k, rc in enumerate(order) for _ in entries[rc]]
    jj = [j for rc in order for j in entries[rc]]
    mat = coo_matrix((np.ones(len(ii)), (ii, jj)), shape=(len(order), (n - 1) * q * q)).tocsc()
    assemble = ca.DM(ca.Sparsity(mat.shape[0], mat.shape[1], mat.indptr.tolist(), mat.indices.tolist()), mat.data)
    return sp, assemble


def terrain_function(ca, key: ModelKey):
    """``h(xy (2,), [base, hills (4 H)]) -> ground height (m)``: base, heightmap and Gaussian hills."""
    xy = ca.SX.sym("xy", 2)
    prm = ca.SX.sym("terrain", 1 + 4 * key.hills)
    h = prm[0]
    if key.grid is not None:
        gx, gy, gz = (np.asarray(v, float) for v in key.grid)
        interp = ca.interpolant("heightmap", "linear", [gy, gx], gz.ravel(order="F"))
        h = h + interp(ca.vertcat(xy[1], xy[0]))
    for k in range(key.hills):
        cx, cy, H, sig = (prm[1 + 4 * k + j] for j in range(4))
        h = h + H * ca.exp(-0.5 * ((xy[0] - cx) ** 2 + (xy[1] - cy) ** 2) / sig**2)
    return ca.Function("terrain", [xy, prm], [h])


@dataclass(frozen=True)
class SegmentFunctions:
    cost: Any  # (a, b, planes, ramp_w, common) -> cost (1)
    grad: Any  # same inputs -> d cost / d(a, b) (2 dim)
    hess: Any  # same inputs, lam_f, lam_alt (samples) -> vec of the (2 dim)^2 Lagrangian Hessian block
    rows: Any  # (a, b, planes, common) -> plane rows at a (K), at b (K), altitude rows at the samples


def segment_functions(ca, key: ModelKey) -> SegmentFunctions:
    """One segment a-b (m): its weighted cost, plane rows and altitude rows, and their derivatives.

    ``common = [S, c_len, c_alt, c_thr, c_obs, c_nf, margin, influence, cruise, base, reg m / L0^2,
    threats, hills, fence]``. The cost is ``c_len |u| + |u| * trapezoid[...] + reg m |u|^2 / L0^2``.
    """
    dim, K, ns = key.dim, key.slots, key.samples
    a, b = ca.SX.sym("a", dim), ca.SX.sym("b", dim)
    pl = ca.SX.sym("planes", K * (dim + 1))
    rw = ca.SX.sym("ramp_w", 2 * K)
    rp = ca.SX.sym("ramp_planes", (ns + 2) * (dim + 1))  # slot 0's piece, tangent at each sample
    n_thr = key.threats * (dim + 2)
    common = ca.SX.sym("common", 11 + n_thr + 4 * key.hills + 6)
    S, c_len, c_alt, c_thr, c_obs, c_nf, margin, influence, cruise = (common[j] for j in range(9))
    base, reg = common[9], common[10]
    threats = common[11 : 11 + n_thr]
    terrain = terrain_function(ca, key)
    tprm = ca.vertcat(base, common[11 + n_thr : 11 + n_thr + 4 * key.hills])
    fence = common[11 + n_thr + 4 * key.hills :]
    u = b - a
    length = ca.sqrt(ca.sumsqr(u) + EPS * S**2)
    ts = [k / (ns + 1) for k in range(ns + 2)]
    wts = [0.5 if k in (0, ns + 1) else 1.0 for k in range(ns + 2)]
    acc = 0
    alt_rows = []
    for j, (t, wt) in enumerate(zip(ts, wts, strict=True)):
        q = a + t * u
        # The nearest piece's ramp. In 3D on the larger of two lower bounds of the clearance: the slot's
        # plane (through the segment's nearest point) and the plane tangent at this sample's own nearest
        # point; with the slot's alone, samples far from that point were overcharged, and the NLP paid
        # turns and climbs for clearance (paper_3d refined above its plan's cost, 2 of 10 random 3D
        # worlds fell back). In 2D the tangent planes changed no outcome on the random suite and cost
        # ~0.1 s a round, so the slot's plane stands alone there.
        c = ca.dot(pl[:dim], q) - pl[dim] + margin
        if dim == 3:
            c = ca.fmax(c, ca.dot(rp[j * (dim + 1) : j * (dim + 1) + dim], q) - rp[j * (dim + 1) + dim])
        r = softplus(ca, 1.0 - c / influence)
        ramp_o, ramp_n = rw[0] * r, rw[1] * r
        f = c_obs * _smax(ramp_o, _fence(ca, q, fence)) + c_nf * ramp_n
        for k in range(key.threats):
            c = threats[k * (dim + 2) : k * (dim + 2) + dim]
            R, inten = threats[k * (dim + 2) + dim], threats[k * (dim + 2) + dim + 1]
            d = ca.fmax(ca.sqrt(ca.sumsqr(q - c) + EPS * S**2), 1e-3)
            f = f + c_thr * inten * softplus(ca, R / d - 1.0)
        if dim == 3:
            agl = q[2] - terrain(q[:2], tprm)
            f = f + c_alt * ca.sqrt((agl - cruise) ** 2 + (1e-3 * S) ** 2)
            if 0 < t < 1 and (key.grid is not None or key.hills):
                alt_rows.append(agl / S)
        acc = acc + wt * f
    cost = c_len * length + length * acc / (ns + 1) + reg * ca.sumsqr(u)
    ab = ca.vertcat(a, b)
    alt = ca.vertcat(*alt_rows) if alt_rows else ca.SX(0, 1)
    lam_f, lam_alt = ca.SX.sym("lam_f"), ca.SX.sym("lam_alt", alt.numel())
    hess = ca.hessian(lam_f * cost + ca.dot(lam_alt, alt), ab)[0]
    ins = [a, b, pl, rw, rp, common]
    rows_a = [ca.dot(pl[k * (dim + 1) : k * (dim + 1) + dim], a) - pl[k * (dim + 1) + dim] for k in range(K)]
    rows_b = [ca.dot(pl[k * (dim + 1) : k * (dim + 1) + dim], b) - pl[k * (dim + 1) + dim] for k in range(K)]
    return SegmentFunctions(
        cost=ca.Function("segment_cost", ins, [cost]),
        grad=ca.Function("segment_grad", ins, [ca.gradient(cost, ab)]),
        hess=ca.Function("segment_hess", [*ins, lam_f, lam_alt], [ca.vec(ca.densify(hess))]),
        rows=ca.Function("segment_rows", [a, b, pl, common],
                         [ca.vertcat(*rows_a) / S, ca.vertcat(*rows_b) / S, alt]),
    )


def _smax(a, b):
    """Smooth max of two ramps (>= 0): exact where either is 0, between max(a, b) and max + min / 2."""
    return a + b - a * b / (a + b + 1.0 / _BETA)


def _fence(ca, q, fence):
    """The boundary fence at ``q`` (m): the smooth max of the ramps of the nearer x wall and the nearer y
    wall (clearance ``half-width - |q - centre|``, the absolute value smoothed); 0 when off."""
    ramps = []
    for j in range(2):
        c = fence[2 + j] - ca.sqrt((q[j] - fence[j]) ** 2 + (1e-6 * fence[2 + j]) ** 2)
        ramps.append(softplus(ca, 1.0 - c / fence[4]))
    return fence[5] * _smax(ramps[0], ramps[1])
