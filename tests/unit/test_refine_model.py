"""The refinement NLP's hand-assembled derivatives against CasADi's own AD of the same model.

The model adds per-segment gradient and Hessian blocks into the banded Lagrangian Hessian itself (see
``RefineNLP``); an error in that assembly would not crash IPOPT, it would slow or misdirect it. The
reference here is independent: the solver's oracle ``(x, p) -> (f, g)`` expanded to SX and
differentiated by CasADi.
"""

from __future__ import annotations

import numpy as np
import pytest

ca = pytest.importorskip("casadi")

from skyroute.refine.model import ModelKey, RefineNLP  # noqa: E402

GRID = ((0.0, 10.0, 20.0), (0.0, 10.0), ((1.0, 2.0, 3.0), (4.0, 5.0, 6.0)))
KEYS = [
    ModelKey(2, 7, 3, 3, 1, 0, None, ()),  # 2D with a threat
    ModelKey(3, 6, 2, 3, 2, 2, None, ()),  # 3D over Gaussian hills: altitude rows at the samples
    ModelKey(3, 6, 2, 3, 0, 0, GRID, ()),  # 3D over a heightmap
]


@pytest.mark.parametrize("key", KEYS, ids=["2d-threat", "3d-hills", "3d-heightmap"])
def test_structured_derivatives_match_casadi_ad(key):
    model = RefineNLP(key)
    solver = model._solver_for(False, False)
    oracle = solver.oracle().expand()
    x, p = ca.SX.sym("x", model.n_variables), ca.SX.sym("p", model.parameters.size)
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", model.n_constraints)
    f, g = oracle(x, p)
    ref = ca.Function("ref", [x, p, lam_f, lam_g],
                      [ca.gradient(f, x), ca.jacobian(g, x), ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])])
    rng = np.random.default_rng(3)
    for _ in range(3):
        xv, pv = rng.normal(size=model.n_variables), rng.uniform(0.5, 2.0, size=model.parameters.size)
        lf, lg = rng.uniform(0.1, 1.0), rng.normal(size=model.n_constraints)
        grad_ref, jac_ref, hess_ref = (np.asarray(ca.DM(v).full()) for v in ref(xv, pv, lf, lg))
        _, grad = solver.get_function("nlp_grad_f")(xv, pv)
        _, jac = solver.get_function("nlp_jac_g")(xv, pv)
        hess = solver.get_function("nlp_hess_l")(xv, pv, lf, lg)
        for got, want in ((grad, grad_ref), (jac, jac_ref), (hess, hess_ref)):
            got = np.asarray(ca.DM(got).full())
            np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-10 * max(1.0, np.abs(want).max()))
