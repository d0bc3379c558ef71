"""The refinement NLP: one parametric CasADi model per structure, solved by IPOPT.

The structure is ``(dim, N, slots, samples, threat slots, hill slots, heightmap, IPOPT options)``.
Everything that belongs to one world, one set of weights or one round of the corridor loop is a
parameter or a bound of the solve: the frame (origin ``o``, scale ``S``), the weights, the separating
planes and which shape group each slot stands for, threats, hills, vehicle limits, courses, altitude
band. A new round, a new world of the same size, a study variant or an online window therefore
re-solves the cached model without calling ``nlpsol`` again.

Decision variables are the scaled interior waypoints ``X`` (world ``P = o + S X``) and the turn epigraph
``tau`` (a smoothed ``|theta|`` is stiff at 0 for short segments: IPOPT then ran out of iterations on most
worlds). Start and goal are parameters, not variables fixed by equal bounds: IPOPT's default treatment of
fixed variables removes them anyway, but through CasADi it cost a second objective-gradient call per
iteration (10-15% of a 2D solve).
With ``u_i = P_{i+1} - P_i``, ``h_i`` its horizontal part and ``theta_i = atan2(h_{i-1} x h_i, h_{i-1} . h_i)``:

Objective (CostModel's weighted terms, smooth where it is not)::

    c_len sum |u_i| + c_turn sum tau_i + sum_i |u_i| * trapezoid_t [c_alt f_alt + c_thr f_thr + c_obs f_obs + c_nf f_nf]
      + rho (N - 1) sum (|u_i| - L0 / (N - 1))^2 / L0^2        (3D: rho (N - 1) sum |u_i|^2 / L0^2)

``f_alt = sqrt((agl - cruise)^2 + eps)``, ``f_thr = sum_k I_k softplus(R_k / d_k - 1)``, and the ramps
``softplus(1 - c / influence)`` per slot, with ``c`` the clearance to the slot's plane (a lower bound of
the clearance to its piece, so the ramp is never under-charged). ``f_obs`` and ``f_nf`` are each the
smooth max (a P-norm) of the ramps of their group's slots, as CostModel charges the nearest shape of
the group; over terrain ``f_obs`` also holds the ground's ramp (CostModel's obstacle clearance includes
the ground: the vertical gap scaled by the slope). ``f_obs`` also holds the boundary fence:
``softplus(1 - c_w / boundary_margin)`` for the nearer wall in x and the nearer in y (``c_w`` the clearance
to the wall beyond the vehicle radius; one ramp per axis, not four, keeps the objective's evaluation cheap). Like
CostModel, which takes the larger of the obstacle ramp and the nearest wall's, the walls and the obstacle
ramp are combined by a smooth max, ``smax(a, b) = a + b - ab / (a + b + 1 / beta)``: exact where either is
0 (so the fence costs nothing away from the walls, and the ramp is unchanged away from them), never below
``max(a, b)``, and at most ``min(a, b) / 2`` above it. A plain sum would make every point of a gap between a
wall and an obstacle cost the same (the two linear ramps add up to a constant), so nothing would keep the
path in the middle of the gap. The spacing regulariser picks one of
the equal-cost placements of waypoints along straight runs.

Constraints, each in the units a verifier reads:

* turn: ``-tau_i <= theta_i <= tau_i`` with ``tau_i <= max_turn`` (a variable bound, in radians; ``tau_i >= 0``
  follows from the rows, and as a bound too it made straight stretches degenerate);
* segment length: ``|h_i| >= l_min`` (keeps headings defined and, with ``l_min >= 2 R sin(max_turn / 2)``,
  the turn radius above the vehicle's ``turn_radius_limit``), ``|u_i| <= l_max``;
* start course ``e_0``: ``e_0 x h_0 = 0``, ``e_0 . h_0 >= l_min``; attack course ``e_a`` within ``tol``:
  ``e_a . h / |h| >= cos(tol)`` (or the equality form for a tolerance below 0.2 deg);
* climb and dive: ``-dive <= atan2(dz_i, |h_i|) <= climb`` (radians, 3D);
* altitude band and terrain clearance at waypoints and samples (3D); with terrain also per segment
  ``floor_i <= z <= ceiling_i`` at both ends (affine), where the corridor loop sets ``floor_i`` to the
  highest ground over a box the segment cannot leave in this round plus the clearance, and
  ``ceiling_i`` to the lowest ground plus ``altitude.max``: the whole segment then clears the floor
  between the samples too, however narrow a peak (see :meth:`~.loop.Setup.set_ground`);
* collision: per segment and slot, both endpoints beyond the slot's plane ``n . P >= beta`` (affine): the
  whole swept segment is then clear of the convex piece behind it (see :mod:`.corridor`).
"""

from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import kernels
from .deadline import Effort, deadline_callback
from .segment import EPS, block_assembly, segment_functions, terrain_function

_CACHE: OrderedDict[ModelKey, RefineNLP] = OrderedDict()
_CACHE_SIZE = 8

IPOPT_DEFAULTS: dict[str, Any] = {
    "print_level": 0,
    "sb": "yes",
    "max_iter": 300,
    # Optimality loosely (the corridor loop re-solves anyway), feasibility tightly (the verifier reads it).
    "tol": 1e-5,
    "constr_viol_tol": 1e-8,
    "acceptable_tol": 1e-3,
    "acceptable_constr_viol_tol": 1e-8,
    "acceptable_iter": 2,
    "mu_strategy": "adaptive",
    # The KKT systems are small: MUMPS's permutation and scaling cost more than they save.
    "mumps_permuting_scaling": 0,
    "mumps_scaling": 0,
    # One refinement step of every KKT solve was 4-5% of a re-solve; IPOPT still refines when a residual
    # is not small (residual_ratio_max).
    "min_refinement_steps": 0,
}
"""IPOPT options unless overridden; rows are scaled so that 1e-8 is far below every verification tolerance."""

WARM_OPTIONS: dict[str, Any] = {
    "warm_start_init_point": "yes",
    "mu_strategy": "monotone",
    "mu_init": 1e-4,
    "warm_start_bound_push": 1e-6,
    "warm_start_bound_frac": 1e-6,
    "warm_start_slack_bound_push": 1e-6,
    "warm_start_slack_bound_frac": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
}
"""Over the defaults for a round that starts from the previous round's solution and multipliers: the
iterate is already near a KKT point of a problem that changed only in its planes, and re-centring it
(IPOPT's default mu_init = 0.1 and bound push) cost 100-300 iterations a round, against 10-40 warm."""

POLISH_OPTIONS: dict[str, Any] = {"acceptable_iter": 0}
"""Over the others for a refinement that stopped at IPOPT's acceptable level above the plan's cost: no
acceptable stop. The early stop saves a third of the iterations on most worlds, but where the plan's
straight line is a saddle of the objective it stopped on the way to the nearest minimum, above the
plan (random 3D world 7: 0.0378 against the plan's 0.0332; run to tolerance, 0.0299)."""

CALLBACK_STEP = 5
"""IPOPT iterations between two looks at the deadline: a time limit is overrun by at most this many
iterations (milliseconds on the worlds of the benchmarks)."""

TERM_ORDER = ("length", "turn", "altitude", "threat", "obstacle", "no_fly")
"""Objective coefficients in parameter order (attack is a constraint here, not a cost)."""


@dataclass(frozen=True)
class ModelKey:
    """What fixes the model's structure; everything else is a parameter."""

    dim: int
    n: int
    slots: int
    samples: int
    threats: int
    hills: int
    grid: tuple | None  # (x, y, z) heightmap as tuples, or None
    ipopt: tuple  # sorted (option, value) pairs


@dataclass
class Solution:
    """One IPOPT solve: scaled ``x``, multipliers, objective, return status, iterations, wall time (s)."""

    x: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    f: float
    return_status: str
    success: bool
    iterations: int
    time_s: float
    stats: dict
    chosen: list | None = None  # the pieces in each segment's slots (set by the corridor loop)
    stopped: str | None = None  # "time limit" or "iteration limit" when the effort ran out in this solve


class _Layout:
    """Named slices of one flat vector (parameters or constraint rows)."""

    def __init__(self):
        self.slices: dict[str, slice] = {}
        self.size = 0

    def add(self, name: str, k: int) -> slice:
        self.slices[name] = slice(self.size, self.size + k)
        self.size += k
        return self.slices[name]


class RefineNLP:
    """The NLP of this module for one :class:`ModelKey`; :meth:`solve` re-solves it with new parameters.

    The objective is a sum of per-segment terms, each depending on one segment's two waypoints. Its
    derivatives are generated once on one segment's small SX function (value, gradient and the
    ``2 dim x 2 dim`` Hessian block) and mapped over the segments; the blocks are added into the
    banded Lagrangian Hessian by one constant sparse matrix. Expanding the whole graph instead made
    CasADi differentiate every segment's copy separately: 0.3-0.5 s per build in 2D and 0.7-1.3 s in
    3D, for derivatives that are all the same function. The constraints are cheap and are expanded.
    """

    def __init__(self, key: ModelKey):
        import casadi as ca

        t0 = time.perf_counter()
        self.key = key
        v = _variables(ca, key)
        self.parameters = v.par
        J, seg_args = _objective(ca, key, v)
        self.rows, gvec, n_alt = _constraints(ca, key, v)
        jac_g, self._g, rest = _constraint_derivatives(ca, key, v, gvec, self.rows, n_alt)
        opts = dict(IPOPT_DEFAULTS)
        opts.update(dict(key.ipopt))
        self.ipopt_options = opts
        self._callback = deadline_callback(ca, v.xvec.numel(), gvec.numel(), v.P.numel())
        self._nlp = {"x": v.xvec, "p": v.P, "f": J, "g": gvec}
        # lam_p is never read: not computing it saves an evaluation of the objective's derivatives a solve.
        # The deadline is read every CALLBACK_STEP iterations: called at every one, the callback (CasADi
        # copying the iterate out, then Python) was 7% of a 2D re-solve.
        self._common_opts = {"print_time": False, "error_on_fail": False, "calc_lam_p": False, "jac_g": jac_g,
                             "iteration_callback": self._callback, "iteration_callback_step": CALLBACK_STEP}
        self._objective_parts = (ca, key, v, J, seg_args, self.rows, n_alt, rest)
        self._kernels = kernels.start(ca, v.fns, key)
        compiled = self._kernels.ready() if self._kernels is not None else None
        self._use(compiled or v.fns, compiled is not None)
        for warm in (False, True):
            self._solver_for(warm, False)
        self.n_variables = int(v.xvec.numel())
        self.n_constraints = int(gvec.numel())
        self.build_s = time.perf_counter() - t0

    def _use(self, fns, compiled: bool) -> None:
        """Derive IPOPT's gradient and Hessian from the segment functions ``fns``; drop solvers made before."""
        ca, key, v, J, seg_args, rows, n_alt, rest = self._objective_parts
        if fns.cost is not v.fns.cost:
            J, _ = _objective(ca, key, v, fns)
        grad_f, hess_lag = _objective_derivatives(ca, key, v, J, fns, seg_args, rows, n_alt, rest)
        self._nlp["f"] = J
        self._common_opts.update(grad_f=grad_f, hess_lag=hess_lag)
        self._solvers: dict[tuple[bool, bool], Any] = {}
        self.compiled = compiled

    def _switch_if_compiled(self) -> None:
        """Move to the compiled kernels once their library exists (see :mod:`.kernels`): a few ms, once."""
        if self._kernels is not None and not self.compiled:
            compiled = self._kernels.ready()
            if compiled is not None:
                self._use(compiled, True)
            elif not self._kernels.pending():
                self._kernels = None  # no library and nothing compiling it (the compile failed): stop asking

    def _solver_for(self, warm: bool, polish: bool, max_iter: int | None = None):
        """The nlpsol for a cold or warm start, stopping at IPOPT's acceptable level or (``polish``) only at
        its tolerance, after at most ``max_iter`` iterations if given; each is about 4 ms to create on the
        shared functions, the polishing and capped ones on demand."""
        import casadi as ca

        if max_iter is None and (warm, polish) in self._solvers:
            return self._solvers[warm, polish]
        opts = dict(self.ipopt_options)
        if warm:
            opts.update(WARM_OPTIONS)
        if polish:
            opts.update(POLISH_OPTIONS)
        opts.update(dict(self.key.ipopt))
        if max_iter is not None:
            opts["max_iter"] = max_iter
        name = "skyroute_refine" + ("_warm" if warm else "") + ("_polish" if polish else "")
        solver = ca.nlpsol(name, "ipopt", self._nlp, {"ipopt": opts, **self._common_opts})
        if max_iter is None:  # one per remaining budget is not kept, or a long study would hoard them
            self._solvers[warm, polish] = solver
        return solver

    def residual_rows(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Constraint values at scaled ``x`` with parameters ``p``."""
        return np.asarray(self._g(x, p), float).ravel()

    def solve(self, x0: np.ndarray, p: np.ndarray, lbx: np.ndarray, ubx: np.ndarray, lbg: np.ndarray,
              ubg: np.ndarray, *, lam_g0: np.ndarray | None = None, lam_x0: np.ndarray | None = None,
              effort: Effort | None = None, polish: bool = False) -> Solution:
        """One IPOPT solve from scaled ``x0``; stops when ``effort`` runs out (its deadline passes or its
        iterations are spent; the solve's iterations are charged to it). Never raises for a solver
        failure (the status says it). With multipliers ``lam_g0``, ``lam_x0`` (the previous round's) the
        solve is warm-started (:data:`WARM_OPTIONS`); with ``polish`` it runs to IPOPT's tolerance
        (:data:`POLISH_OPTIONS`)."""
        effort = effort if effort is not None else Effort()
        self._switch_if_compiled()
        self._callback.reset(effort.deadline)
        # The iteration budget is IPOPT's own max_iter, which it tests after convergence: a solve that
        # converges at the budget's last iteration succeeds (a callback, called before that test, had
        # stopped it there).
        cap = int(effort.iterations) if effort.iterations < self.ipopt_options.get("max_iter", 3000) else None
        t0 = time.perf_counter()
        args = {"x0": x0, "p": p, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        if lam_g0 is not None:
            args["lam_g0"], args["lam_x0"] = lam_g0, lam_x0
        solver = self._solver_for(lam_g0 is not None, polish, cap)
        sol = solver(**args)
        elapsed = time.perf_counter() - t0
        stats = solver.stats()
        x = np.asarray(sol["x"], float).ravel()
        status = str(stats.get("return_status", "unknown"))
        stopped = self._callback.stopped
        if cap is not None and status == "Maximum_Iterations_Exceeded":
            stopped = "iteration limit"
        success = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and bool(np.all(np.isfinite(x)))
        plain = {k: v for k, v in stats.items() if isinstance(v, bool | int | float | str)}
        iterations = int(stats.get("iter_count", 0))
        effort.spend(iterations)
        return Solution(np.clip(x, lbx, ubx), np.asarray(sol["lam_g"], float).ravel(), np.asarray(sol["lam_x"], float).ravel(),
                        float(sol["f"]), status, success, iterations, elapsed, plain, stopped=stopped)


@dataclass
class _Symbols:
    """The model's symbols: parameter layout and vector, named parameters, decision variables, derived terms."""

    par: _Layout
    P: Any  # all parameters, in layout order
    sym: dict  # name -> parameter symbol
    tau: Any  # (n - 2) turn epigraph
    xvec: Any  # decision vector [vec(X); tau]
    W: Any  # (dim, n) waypoints in metres
    U: Any  # (dim, n - 1) scaled segments
    h2: Any  # squared horizontal segment lengths (scaled)
    hn: Any  # smoothed horizontal segment lengths (scaled)
    fns: Any  # the per-segment SX functions
    common: Any  # the segment functions' shared parameter vector (see segment_functions)


def _variables(ca, key: ModelKey) -> _Symbols:
    """Parameters (everything a world, weights or round sets) and decision variables of the model."""
    dim, n, K, m = key.dim, key.n, key.slots, key.n - 1
    par, sym = _Layout(), {}

    def p(name, k):
        par.add(name, k)
        sym[name] = ca.MX.sym(name, k)

    for name, k in (("origin", dim), ("scale", 1), ("coef", len(TERM_ORDER)), ("reg", 1), ("L0", 1), ("lmin", 1),
                    ("lmax", 1), ("start_course", 2), ("attack_course", 2), ("attack_cos", 1),
                    ("planes", m * K * (dim + 1)), ("ramp_weights", m * K * 2),
                    ("ramp_planes", m * (key.samples + 2) * K * (dim + 1)), ("margin", 1), ("influence", 1),
                    # fence: centre (x, y) and half-widths of the walls offset by the radius, margin, on (1/0)
                    ("fence", 6), ("radius", 1), ("threats", key.threats * (dim + 2)), ("cruise", 1), ("terrain_base", 1),
                    ("hills", key.hills * 4), ("ends", 2 * dim)):
        p(name, k)
    if key.grid is not None or key.hills > 0:
        p("ground_floor", m)
        p("ground_ceiling", m)
    Xi = ca.MX.sym("x", dim, n - 2)
    X = ca.horzcat(sym["ends"][:dim], Xi, sym["ends"][dim:])
    tau = ca.MX.sym("tau", n - 2)  # epigraph of |theta_i|: exact L1 turn cost, smooth rows
    S, coef, q = sym["scale"], sym["coef"], sym
    U = X[:, 1:] - X[:, :-1]
    h2 = U[0, :] ** 2 + U[1, :] ** 2
    # In 2D the regulariser is reg m / L0^2 sum (|u_i| - L0 / m)^2 up to a constant: its |u|^2 part goes
    # into the segments, its linear part here. It favours even spacing without charging length (sum |u|^2
    # alone adds 2 reg / L0 a metre to the length weight: 10% of it at 2D's weight). 3D's weight is 1000
    # times smaller, its bias 1e-4 of the length weight, and 3D keeps the plain form.
    c_len = coef[0] - 2 * q["reg"] / q["L0"] if key.dim == 2 else coef[0]
    common = ca.vertcat(S, c_len, coef[2:6], q["margin"], q["influence"], q["cruise"], q["terrain_base"],
                        q["reg"] * m / q["L0"] ** 2, q["threats"], q["hills"], q["fence"], q["radius"])
    return _Symbols(par, ca.vertcat(*[sym[k] for k in par.slices]), sym, tau, ca.vertcat(ca.vec(Xi), tau),
                    ca.repmat(sym["origin"], 1, n) + S * X, U, h2, ca.sqrt(h2 + EPS), segment_functions(ca, key),
                    common)


def _objective(ca, key: ModelKey, v: _Symbols, fns=None):
    """``J = c_turn sum tau + sum_i segment_cost_i`` (from the segment functions ``fns``, default the SX
    ones), and the mapped segment functions' arguments."""
    q, m = v.sym, key.n - 1
    PL = ca.reshape(q["planes"], key.slots * (key.dim + 1), m)
    RW = ca.reshape(q["ramp_weights"], 2 * key.slots, m)
    RP = ca.reshape(q["ramp_planes"], (key.samples + 2) * key.slots * (key.dim + 1), m)
    seg_args = [v.W[:, :-1], v.W[:, 1:], PL, RW, RP, ca.repmat(v.common, 1, m)]
    return q["coef"][1] * ca.sum1(v.tau) + ca.sum2((fns or v.fns).cost.map(m, "serial")(*seg_args)), seg_args


def _constraints(ca, key: ModelKey, v: _Symbols):
    """The constraint rows by named block (see the module docstring), their vector and the number of
    waypoint altitude rows at the head of the ``altitude`` block."""
    dim, n, m, q = key.dim, key.n, key.n - 1, v.sym
    S, W, U, h2, hn = q["scale"], v.W, v.U, v.h2, v.hn
    Hx, Hy = U[0, :], U[1, :]
    e0, ea = q["start_course"], q["attack_course"]
    theta = ca.atan2(Hx[:-1] * Hy[1:] - Hy[:-1] * Hx[1:], Hx[:-1] * Hx[1:] + Hy[:-1] * Hy[1:])
    seg_rows = v.fns.rows.map(m, "serial")(W[:, :-1], W[:, 1:], ca.reshape(q["planes"], key.slots * (dim + 1), m),
                                          ca.repmat(v.common, 1, m))
    rows, g = _Layout(), []

    def add(name, expr):
        expr = ca.vec(expr)
        rows.add(name, expr.numel())
        g.append(expr)

    add("turn_upper", theta.T - v.tau)
    add("turn_lower", -theta.T - v.tau)
    lmin_s, lmax_s = q["lmin"] / S, q["lmax"] / S
    add("length_min", (h2 - lmin_s**2) * m**2)
    # Keeps the samples of the cost integrals (and altitude rows) dense however the waypoints regroup:
    # without it the optimiser stretches segments across what their few samples cannot see.
    add("length_max", (ca.sum1(U**2) - lmax_s**2) * m**2)
    add("start_cross", (e0[0] * Hy[0] - e0[1] * Hx[0]) * m)
    add("start_dot", (e0[0] * Hx[0] + e0[1] * Hy[0] - lmin_s) * m)
    add("attack_cross", (ea[0] * Hy[-1] - ea[1] * Hx[-1]) * m)
    add("attack_dot", (ea[0] * Hx[-1] + ea[1] * Hy[-1] - lmin_s) * m)
    add("attack_cos", (ea[0] * Hx[-1] + ea[1] * Hy[-1]) / hn[-1] - q["attack_cos"])
    if dim == 3:
        add("climb", ca.atan2(U[2, :], hn))
    n_alt = 0
    if "ground_floor" in q:  # without terrain the altitude band is a bound on z
        terrain = terrain_function(ca, key).map(n - 2, "serial")
        ground = terrain(W[:2, 1:-1], ca.vertcat(q["terrain_base"], q["hills"]))
        n_alt = n - 2
        add("altitude", ca.horzcat((W[2, 1:-1] - ground) / S, ca.vec(seg_rows[2]).T))
        # Both ends above the segment's floor, below its ceiling: the straight segment between them is too.
        floor, ceiling = q["ground_floor"], q["ground_ceiling"]
        add("ground_floor", ca.horzcat(W[2, :-1] - floor.T, W[2, 1:] - floor.T) / S)
        add("ground_ceiling", ca.horzcat(ceiling.T - W[2, :-1], ceiling.T - W[2, 1:]) / S)
    add("planes_start", seg_rows[0])  # segment-major: row i * K + k
    add("planes_end", seg_rows[1])
    return rows, ca.vertcat(*g), n_alt


def _constraint_derivatives(ca, key: ModelKey, v: _Symbols, gvec, rows: _Layout, n_alt: int):
    """``nlp_jac_g``, ``g`` for residuals, and the Lagrangian Hessian's part that is not per segment:
    ``(lam_f, lam_g, H_rest)`` with ``H_rest`` the expanded Hessian of the nonlinear rows (upper triangle)."""
    xvec, P = v.xvec, v.P
    # Constraints: expanded (cheap), with their Jacobian.
    xs, ps = ca.SX.sym("x", xvec.numel()), ca.SX.sym("p", P.numel())
    g_sx = ca.Function("g", [xvec, P], [gvec]).expand()(xs, ps)
    jac_g = ca.Function("nlp_jac_g", [xs, ps], [g_sx, ca.jacobian(g_sx, xs)])
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", gvec.numel())
    keep = [i for name, sl in rows.slices.items() if not name.startswith("planes") for i in range(sl.start, sl.stop)
            if not (name == "altitude" and i >= sl.start + n_alt)]
    lr = ca.SX.sym("lam", len(keep))
    rest_sx = ca.Function("g_rest", [xvec, P], [gvec[keep]]).expand()(xs, ps)
    h_rest = ca.Function("h_rest", [xs, ps, lr], [ca.triu(ca.hessian(ca.dot(lr, rest_sx), xs)[0])])
    return jac_g, ca.Function("g", [xs, ps], [g_sx]), (lam_f, lam_g, h_rest(xvec, P, lam_g[keep]))


def _objective_derivatives(ca, key: ModelKey, v: _Symbols, J, fns, seg_args, rows: _Layout, n_alt: int, rest):
    """``nlp_grad_f`` and ``nlp_hess_l`` (upper triangle) for IPOPT from the segment functions ``fns`` (the
    SX ones, or their compiled :mod:`.kernels`), with ``rest`` from :func:`_constraint_derivatives`."""
    dim, n, m = key.dim, key.n, key.n - 1
    S, coef = v.sym["scale"], v.sym["coef"]
    xvec, P = v.xvec, v.P
    # Objective gradient: each segment's (a, b) gradient (m) added into its interior waypoints (scaled):
    # waypoint j gets segment j's a-part and segment j - 1's b-part.
    G = fns.grad.map(m, "serial")(*seg_args)
    GX = G[:dim, 1:] + G[dim:, :-1]
    grad_f = ca.Function("nlp_grad_f", [xvec, P], [J, ca.vertcat(ca.vec(GX) * S, coef[1] * ca.MX.ones(n - 2))])
    # Lagrangian Hessian: the segment blocks (cost and sampled altitude rows; the plane rows are affine),
    # plus the expanded Hessian of the nonlinear rows that are not per-segment.
    lam_f, lam_g, h_rest = rest
    lam_alt = ca.MX(0, m)
    if n_alt:
        alt = rows.slices["altitude"]
        lam_alt = ca.reshape(lam_g[alt.start + n_alt : alt.stop], key.samples, m)
    HS = fns.hess.map(m, "serial")(*seg_args, ca.repmat(lam_f, 1, m), lam_alt)
    sp_seg, assemble = block_assembly(dim, n, xvec.numel())
    H = ca.MX(sp_seg, ca.mtimes(assemble, ca.vec(HS))) * S**2
    hess_lag = ca.Function("nlp_hess_l", [xvec, P, lam_f, lam_g], [H + h_rest])
    return grad_f, hess_lag


def is_cached(key: ModelKey) -> bool:
    """Whether the model for ``key`` is already built in this process."""
    return key in _CACHE


def model_for(key: ModelKey) -> tuple[RefineNLP, bool]:
    """The process-wide cached model for ``key`` (built on first use); also whether it was built now."""
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key], False
    model = RefineNLP(key)
    _CACHE[key] = model
    if len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return model, True
