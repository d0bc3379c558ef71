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


def _model_and_true_cost(scenario, path: np.ndarray, weights):
    """The model's objective at ``path`` with its planes linearised there (regulariser off), and
    CostModel's weighted cost of the same path."""
    from skyroute.core.cost import CostModel
    from skyroute.refine.corridor import Corridor
    from skyroute.refine.model import model_for
    from skyroute.refine.setup import Setup

    cost = CostModel(scenario).with_weights(weights)
    setup = Setup(scenario, cost, len(path), margin=0.01, l_min=0.01, l_max=1e4,
                  ref_length=float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))))
    model, _ = model_for(setup.key)
    p = setup.parameters(model)
    p[model.parameters.slices["reg"]] = 0.0
    corridor = Corridor(scenario, setup.key.slots, cost.influence + 1.0)
    setup.set_planes(model, p, *corridor.planes(path), corridor, path)
    f = model._solver_for(False, False).get_function("nlp_grad_f")
    return float(f(setup.to_x(path), p)[0]), cost.evaluate(path).objective


_ONLY = {term: 0.0 for term in ("length", "turn", "altitude", "threat", "obstacle", "no_fly", "attack")}


@pytest.mark.parametrize("term", ["obstacle", "no_fly"])
def test_the_ramps_at_the_linearisation_path_are_what_the_cost_model_charges_2d(term):
    """A path between a U-shaped prism (split into convex pieces) and a no-fly box, each 1 m away: the
    model charged the U's ramp at half (each piece weighed 1 / pieces) and the no-fly zone not at all
    (only slot 0's ramp was read)."""
    from skyroute import Weights
    from skyroute.io import scenario_from_dict

    scenario = scenario_from_dict({
        "bounds": {"min": [0, 0], "max": [40, 20]}, "start": {"position": [1, 10]}, "goal": {"position": [39, 10]},
        "vehicle": {"radius": 0.0, "max_turn_deg": 60},
        "obstacles": [{"type": "prism", "vertices": [[10, 11], [30, 11], [30, 19], [27, 19], [27, 14], [13, 14],
                                                     [13, 19], [10, 19]]}],
        "no_fly": [{"type": "box", "min": [10, 2], "max": [30, 9]}]})
    path = np.c_[np.linspace(1, 39, 20), np.full(20, 10.0)]
    model, true = _model_and_true_cost(scenario, path, Weights(**{**_ONLY, term: 1.0}))
    assert true > 0.2
    assert true * 0.99 <= model <= true * 1.08  # never under-charged; the smooth max costs a few percent


def test_the_obstacle_ramp_sees_the_ground_as_the_cost_model_does_3d():
    """CostModel's obstacle clearance includes the terrain; the model's ramp did not (0.02 against 0.42)."""
    from skyroute import Weights
    from skyroute.io import scenario_from_dict

    scenario = scenario_from_dict({
        "bounds": {"min": [0, 0, 0], "max": [3000, 2000, 1000]}, "start": {"position": [100, 1000, 150]},
        "goal": {"position": [2900, 1000, 150]},
        "vehicle": {"radius": 5.0, "altitude": {"min": 30, "max": 900, "cruise": 150}},
        "terrain": {"hills": [{"center": [1500, 1000], "height": 100, "sigma": 300}]}})
    path = np.c_[np.linspace(100, 2900, 30), np.full(30, 1000.0), np.full(30, 150.0)]
    model, true = _model_and_true_cost(scenario, path, Weights(**{**_ONLY, "obstacle": 1.0}))
    assert true > 0.3
    assert true * 0.99 <= model <= true * 1.05


def _random_world_2d(rng):
    """Circles and boxes as obstacles, boxes as no-fly zones, in a 40 x 20 m map crossed at y = 10."""
    from skyroute.io import scenario_from_dict

    obstacles, no_fly = [], []
    for _ in range(rng.integers(4, 11)):
        x, y = rng.uniform(4, 36), rng.uniform(7, 13)
        if abs(y - 10) < 1.5:  # clear of the straight path, within the ramps' 2 m of it
            y = 10 + np.sign(y - 10 + 1e-9) * rng.uniform(1.5, 2.5)
        if rng.random() < 0.5:
            obstacles.append({"type": "circle", "center": [x, y], "radius": float(rng.uniform(0.4, 1.2))})
        else:
            w, h = rng.uniform(0.5, 3), rng.uniform(0.5, 1.2)
            (no_fly if rng.random() < 0.5 else obstacles).append(
                {"type": "box", "min": [x, y - h / 2], "max": [x + w, y + h / 2]})
    return scenario_from_dict({
        "bounds": {"min": [0, 0], "max": [40, 20]}, "start": {"position": [1, 10]}, "goal": {"position": [39, 10]},
        "vehicle": {"radius": 0.0, "max_turn_deg": 60}, "obstacles": obstacles, "no_fly": no_fly})


@pytest.mark.parametrize("seed", range(12))
def test_the_ramps_are_never_under_charged_at_the_linearisation_path(seed):
    """Over random worlds (a straight path past circles, boxes and no-fly boxes, some of them closer than
    others to it), the model's obstacle and no-fly charge at the path its planes were taken at is at
    least CostModel's, and within the smooth max's and the planes' overcharge of it."""
    from skyroute import Weights

    scenario = _random_world_2d(np.random.default_rng(seed))
    path = np.c_[np.linspace(1, 39, 20), np.full(20, 10.0)]
    for term in ("obstacle", "no_fly"):
        model, true = _model_and_true_cost(scenario, path, Weights(**{**_ONLY, term: 1.0}))
        assert model >= true * 0.99 - 1e-4, term
        assert model <= true * 1.3 + 0.02, term
