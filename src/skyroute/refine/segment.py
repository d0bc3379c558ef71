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

from .ramps import ramp_cost, softplus

if TYPE_CHECKING:
    from .model import ModelKey

EPS = 1e-12  # squared-length smoothing (scaled units): keeps sqrt differentiable at 0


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
    threats, hills, fence, radius]``. The cost is ``c_len |u| + |u| * trapezoid[...] + reg m |u|^2 / L0^2``.

    The Hessian block is assembled from the samples' own ``dim x dim`` Hessians (each sample ``q = a + t u``
    is affine in ``(a, b)``) and the length's closed form, instead of differentiating the whole segment
    in ``2 dim`` directions: 30% fewer instructions (2D with a threat 4,037 to 2,789; 3D with a threat and four
    hills 7,867 to 5,762).
    """
    dim, K, ns = key.dim, key.slots, key.samples
    a, b = ca.SX.sym("a", dim), ca.SX.sym("b", dim)
    pl = ca.SX.sym("planes", K * (dim + 1))
    rw = ca.SX.sym("ramp_w", 2 * K)
    rp = ca.SX.sym("ramp_planes", (ns + 2) * K * (dim + 1))  # each slot's piece, tangent at each sample
    common = ca.SX.sym("common", 11 + key.threats * (dim + 2) + 4 * key.hills + 7)
    S, c_len, reg = common[0], common[1], common[10]
    point = _point_function(ca, key)
    terrain_rows = dim == 3 and (key.grid is not None or key.hills > 0)
    u = b - a
    length = ca.sqrt(ca.sumsqr(u) + EPS * S**2)
    lam_f = ca.SX.sym("lam_f")
    lam_alt = ca.SX.sym("lam_alt", ns if terrain_rows else 0)
    acc, grad_acc, hess_acc, hess_alt, alt_rows = 0, ca.SX.zeros(2 * dim), ca.SX.zeros(2 * dim, 2 * dim), 0, []
    for j in range(ns + 2):
        t, wt = j / (ns + 1), (0.5 if j in (0, ns + 1) else 1.0)
        E = ca.horzcat((1 - t) * ca.SX.eye(dim), t * ca.SX.eye(dim))  # q = E (a, b)
        f, g, H, agl, H_agl = point(a + t * u, pl, rp[j * K * (dim + 1) : (j + 1) * K * (dim + 1)], rw, common)
        acc, grad_acc, hess_acc = acc + wt * f, grad_acc + wt * (E.T @ g), hess_acc + wt * (E.T @ H @ E)
        if terrain_rows and 0 < j < ns + 1:
            alt_rows.append(agl / S)
            hess_alt = hess_alt + lam_alt[j - 1] / S * (E.T @ H_agl @ E)
    cost = c_len * length + length * acc / (ns + 1) + reg * ca.sumsqr(u)
    D = ca.horzcat(-ca.SX.eye(dim), ca.SX.eye(dim))  # u = D (a, b)
    grad_len = D.T @ u / length
    hess_len = D.T @ (ca.SX.eye(dim) / length - u @ u.T / length**3) @ D
    hess = ((c_len + acc / (ns + 1)) * hess_len + (grad_len @ grad_acc.T + grad_acc @ grad_len.T) / (ns + 1)
            + length * hess_acc / (ns + 1) + 2 * reg * (D.T @ D))
    hess = lam_f * hess + hess_alt
    ins = [a, b, pl, rw, rp, common]
    rows_a = [ca.dot(pl[k * (dim + 1) : k * (dim + 1) + dim], a) - pl[k * (dim + 1) + dim] for k in range(K)]
    rows_b = [ca.dot(pl[k * (dim + 1) : k * (dim + 1) + dim], b) - pl[k * (dim + 1) + dim] for k in range(K)]
    alt = ca.vertcat(*alt_rows) if alt_rows else ca.SX(0, 1)
    return SegmentFunctions(
        cost=ca.Function("segment_cost", ins, [cost]),
        grad=ca.Function("segment_grad", ins, [ca.gradient(cost, ca.vertcat(a, b))]),
        hess=ca.Function("segment_hess", [*ins, lam_f, lam_alt], [ca.vec(ca.densify(hess))]),
        rows=ca.Function("segment_rows", [a, b, pl, common],
                         [ca.vertcat(*rows_a) / S, ca.vertcat(*rows_b) / S, alt]),
    )


def _point_function(ca, key: ModelKey):
    """``(q (m), slot planes, tangent planes, ramp weights, common) -> (f, df/dq, d2f/dq2, agl, d2agl/dq2)``:
    the integrand of a segment's cost at one sample and its height above ground (3D; 0 in 2D)."""
    dim, K = key.dim, key.slots
    q, rw = ca.SX.sym("q", dim), ca.SX.sym("rw", 2 * K)
    pl, rp = ca.SX.sym("pl", K * (dim + 1)), ca.SX.sym("rp", K * (dim + 1))
    n_thr = key.threats * (dim + 2)
    common = ca.SX.sym("common", 11 + n_thr + 4 * key.hills + 7)
    S, c_alt, c_thr, c_obs, c_nf, margin, influence, cruise = (common[j] for j in (0, *range(2, 9)))
    threats = common[11 : 11 + n_thr]
    tprm = ca.vertcat(common[9], common[11 + n_thr : 11 + n_thr + 4 * key.hills])
    fence, radius = common[11 + n_thr + 4 * key.hills : -1], common[-1]
    # Each group's ramp is the (smooth) largest of its slots' ramps, as CostModel's ramp is that of the
    # nearest shape of the group: with slot 0's ramp alone, a no-fly zone beside an obstacle (or a second
    # obstacle across a gap) cost nothing in the NLP, and its rounds were judged on a cost they could
    # not see (shapes_2d: no-fly term 8e-10 in the model, 0.0016 true). In 3D a slot's clearance is the
    # larger of two lower bounds: its plane (through the segment's nearest point) and the plane tangent
    # at this sample's own nearest point; with the slot's alone, samples far from that point were
    # overcharged, and the NLP paid turns and climbs for clearance (paper_3d refined above its plan's
    # cost). In 2D the tangent planes changed no outcome on the random suite and cost ~0.1 s a round.
    clear = []  # the clearances (m) the ramps read: slots, then the ground (terrain), then the two walls
    for k in range(K):
        o = k * (dim + 1)
        c = ca.dot(pl[o : o + dim], q) - pl[o + dim] + margin
        if dim == 3:
            c = ca.fmax(c, ca.dot(rp[o : o + dim], q) - rp[o + dim])
        clear.append(c)
    ground = None
    if dim == 3 and (key.grid is not None or key.hills > 0):
        # CostModel counts the ground as an obstacle (its clearance: the vertical gap scaled by the slope),
        # so the obstacle ramp sees it too; without it the NLP flew lower over hills than the cost it is
        # judged by allows.
        ground = terrain_function(ca, key)(q[:2], tprm)
        clear.append((q[2] - ground) / ca.sqrt(1 + ca.sumsqr(ca.gradient(ground, q))) - radius)
    for j in range(2):  # the nearer x wall and the nearer y wall (the absolute value smoothed)
        clear.append(fence[2 + j] - ca.sqrt((q[j] - fence[j]) ** 2 + (1e-6 * fence[2 + j]) ** 2))
    # The ramps are a function of these few clearances, differentiated in them in closed form
    # (ramps.ramp_cost) and mapped to q by the chain rule: the slots' clearances are affine in q.
    C = ca.vertcat(*clear)
    cv = ca.SX.sym("c", C.numel())
    ramps = ca.Function("ramps", [cv, rw, common],
                        list(ramp_cost(ca, cv, rw, K, ground is not None, c_obs, c_nf, influence, fence)),
                        {"cse": True})  # merges the chain rule's repeated products: 14% fewer instructions
    Rq, gq, Hq = ramps(C, rw, common)
    J = ca.jacobian(C, q)
    H_ramps = J.T @ Hq @ J
    for i in range(K, C.numel()):  # the ground and the walls are curved in q; the slots' planes are not
        H_ramps = H_ramps + gq[i] * ca.hessian(C[i], q)[0]
    f = 0
    for k in range(key.threats):
        c = threats[k * (dim + 2) : k * (dim + 2) + dim]
        R, inten = threats[k * (dim + 2) + dim], threats[k * (dim + 2) + dim + 1]
        d = ca.fmax(ca.sqrt(ca.sumsqr(q - c) + EPS * S**2), 1e-3)
        f = f + c_thr * inten * softplus(ca, R / d - 1.0)
    agl = ca.SX(0)
    if dim == 3:
        agl = q[2] - (ground if ground is not None else terrain_function(ca, key)(q[:2], tprm))
        f = f + c_alt * ca.sqrt((agl - cruise) ** 2 + (1e-3 * S) ** 2)
    H, g = ca.hessian(f, q)
    f, g, H = f + Rq, g + J.T @ gq, H + H_ramps
    return ca.Function("point_cost", [q, pl, rp, rw, common], [f, g, H, agl, ca.hessian(agl, q)[0]])
