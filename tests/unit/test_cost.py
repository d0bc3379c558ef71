"""The seven-term cost model against hand-computed values, and its batch and linearity contracts."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skyroute import TERMS, CostModel, Normalizer, Weights
from skyroute.core.cost import PENALTY_WEIGHT, VIOLATIONS
from skyroute.io import scenario_from_dict

D = 10 * math.sqrt(2)  # start-goal distance of the 2D test worlds


# The hand-computed values below are of the seven terms without the boundary fence (margin 0); the fence
# has its own tests in test_fence_boundary.py.
def scenario(**extra):
    data = {"bounds": {"min": [0, 0], "max": [10, 10], "margin": 0.0}, "start": {"position": [0, 0]}, "goal": {"position": [10, 10]}}
    data.update(extra)
    return scenario_from_dict(data)


def scenario3(**extra):
    data = {
        "bounds": {"min": [0, 0, 0], "max": [100, 100, 500], "margin": 0.0},
        "start": {"position": [0, 0, 200]},
        "goal": {"position": [100, 0, 200]},
        "vehicle": {"max_climb_deg": 45, "max_dive_deg": 30, "altitude": {"min": 50, "max": 400, "cruise": 200}},
    }
    data.update(extra)
    return scenario_from_dict(data)


def path(*pts) -> np.ndarray:
    return np.array(pts, dtype=float)


def midpoint_mean(f, a, b, spacing):
    """The documented per-segment sampling: the mean of f at the midpoints of M = max(2, ceil(L/h)) pieces."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    L = float(np.linalg.norm(b - a))
    m = max(2, math.ceil(L / spacing))
    t = (np.arange(m) + 0.5) / m
    return L * float(np.mean(f(a + t[:, None] * (b - a))))


def test_normalizer_defaults_follow_the_scenario():
    nz = Normalizer.for_scenario(scenario())
    assert (nz.d_sg, nz.length_max, nz.turn_max) == (pytest.approx(D), pytest.approx(3 * D), 2 * math.pi)
    assert (nz.altitude_max, nz.threat_max, nz.obstacle_max, nz.no_fly_max) == (pytest.approx(D), pytest.approx(D), pytest.approx(D), pytest.approx(D))
    s3 = scenario3(vehicle={"max_range": 1000, "altitude": {"min": 50, "max": 400, "cruise": 200}},
                   threats=[{"kind": "sam", "position": [50, 50], "radius": 10, "intensity": 2.5}, {"kind": "gun", "position": [50, 60], "radius": 5}])
    nz3 = Normalizer.for_scenario(s3)
    assert nz3.length_max == 1000 and nz3.altitude_max == pytest.approx(100 * 200) and nz3.threat_max == pytest.approx(100 * 2.5)


def test_straight_line_in_an_empty_world_costs_nothing():
    cm = CostModel(scenario())
    c = cm.evaluate(path([0, 0], [10, 10]))
    assert c.raw["length"] == pytest.approx(D)
    assert all(v == 0.0 for v in c.normalized.values())
    assert c.total == 0.0 and c.penalty == 0.0 and c.objective == 0.0 and c.feasible
    # Collinear intermediate waypoints change nothing (no turn, same length).
    c2 = cm.evaluate(path([0, 0], [2.5, 2.5], [7, 7], [7, 7], [10, 10]))
    assert c2.raw["length"] == pytest.approx(D) and c2.raw["turn"] == 0.0 and c2.total == pytest.approx(0.0, abs=1e-15)


def test_length_normalisation_and_saturation():
    cm = CostModel(scenario(), weights=Weights(length=1))
    detour = cm.evaluate(path([0, 0], [0, 10], [10, 10]))  # 20 m
    assert detour.raw["length"] == pytest.approx(20)
    assert detour.normalized["length"] == pytest.approx((20 - D) / (2 * D))
    assert detour.total == pytest.approx((20 - D) / (2 * D))
    long = cm.evaluate(path([0, 0], [10, 0], [0, 0.0001], [10, 0.0002], [0, 10], [10, 10]))  # > 3 d_sg
    assert long.raw["length"] > 3 * D and long.normalized["length"] == 1.0
    assert long.raw["turn"] > 2 * math.pi and long.saturated == ("length", "turn")  # saturated terms are reported
    assert cm.evaluate(path([0, 0], [0, 10], [10, 10])).saturated == ()
    with_range = CostModel(scenario(vehicle={"max_range": 40}), weights=Weights(length=1))
    assert with_range.evaluate(path([0, 0], [0, 10], [10, 10])).normalized["length"] == pytest.approx((20 - D) / (40 - D))


def test_turn_of_an_l_shaped_path_and_its_violation():
    s = scenario(vehicle={"max_turn_deg": 45})
    cm = CostModel(s, weights=Weights(turn=1))
    c = cm.evaluate(path([0, 0], [10, 0], [10, 10]))
    assert c.raw["turn"] == pytest.approx(math.pi / 2)
    assert c.normalized["turn"] == pytest.approx(0.25) and c.total == pytest.approx(0.25)
    assert c.violations["turn"] == pytest.approx(math.pi / 4)  # 90 deg against a 45 deg limit
    assert c.penalty == pytest.approx(PENALTY_WEIGHT * math.pi / 4) and not c.feasible
    # A zig-zag: 45 + 90 + 45 deg (within the limit only for the 45s); left and right turns both count.
    z = cm.evaluate(path([0, 0], [2, 0], [4, 2], [6, 0], [8, 0]))
    assert z.raw["turn"] == pytest.approx(math.pi) and z.violations["turn"] == pytest.approx(math.pi / 4)
    # A U-turn is pi, and heading changes are horizontal only (3D climbs do not turn).
    assert cm.evaluate(path([0, 0], [5, 0], [1, 0])).raw["turn"] == pytest.approx(math.pi)
    cm3 = CostModel(scenario3())
    assert cm3.evaluate(path([0, 0, 200], [10, 0, 200], [20, 0, 205], [30, 0, 200])).raw["turn"] == pytest.approx(0.0, abs=1e-12)


def test_altitude_integral_is_exact_at_cruise_plus_minus_offsets():
    s = scenario3()
    cm = CostModel(s, weights=Weights(altitude=1), sample_spacing=2.5)  # pieces of even count
    above = cm.evaluate(path([0, 0, 250], [100, 0, 250]))
    assert above.raw["altitude"] == pytest.approx(100 * 50)
    assert above.normalized["altitude"] == pytest.approx(100 * 50 / (100 * (400 - 200)))
    steps = cm.evaluate(path([0, 0, 250], [40, 0, 250], [40, 0, 140], [100, 0, 140]))
    # the vertical leg falls from 50 above cruise to 60 below: its integral of |h - 200| is (50^2 + 60^2) / 2
    assert steps.raw["altitude"] == pytest.approx(40 * 50 + (50**2 + 60**2) / 2 + 60 * 60)
    # |h - cruise| from 50 down to 0 and up to 50: the midpoint rule is exact when the kink falls between pieces
    L = math.hypot(100, 100)
    even = CostModel(s, weights=Weights(altitude=1), sample_spacing=L / 55.5)  # 56 pieces
    assert even.evaluate(path([0, 0, 150], [100, 0, 250])).raw["altitude"] == pytest.approx(L * 25)
    assert cm.evaluate(path([0, 0, 200], [100, 0, 200])).raw["altitude"] == 0.0
    # Over terrain the altitude is above ground.
    flat = scenario3(terrain={"hills": [{"center": [-1e6, -1e6], "height": 0, "sigma": 1}], "base": 30})
    assert CostModel(flat, sample_spacing=2.5).evaluate(path([0, 0, 250], [100, 0, 250])).raw["altitude"] == pytest.approx(100 * 20)
    # 2D worlds have no altitude term.
    assert CostModel(scenario()).evaluate(path([0, 0], [10, 10])).raw["altitude"] == 0.0


def test_threat_term_against_direct_integration():
    threats = [{"kind": "radar", "position": [5, 1], "radius": 3, "intensity": 2.0}, {"kind": "gun", "position": [9, 9], "radius": 0.5, "intensity": 1.0}]
    s = scenario(threats=threats)
    cm = CostModel(s, weights=Weights(threat=1))

    def field(p):
        out = np.zeros(len(p))
        for t in threats:
            d = np.maximum(np.linalg.norm(p - np.array(t["position"]), axis=1), 1e-3)
            out += t["intensity"] * np.maximum(0.0, t["radius"] / d - 1.0)
        return out

    a, b = [0, 0], [10, 0]
    c = cm.evaluate(path(a, b))
    assert c.raw["threat"] == pytest.approx(midpoint_mean(field, a, b, cm.sample_spacing), rel=1e-12)
    # The midpoint rule converges to the integral: 2 * int (3 / sqrt(x^2 + 1) - 1) dx over |x| <= sqrt(8).
    exact = 2 * (2 * 3 * math.asinh(math.sqrt(8)) - 2 * math.sqrt(8))
    fine = CostModel(s, weights=Weights(threat=1), sample_spacing=1e-3)
    assert fine.evaluate(path(a, b)).raw["threat"] == pytest.approx(exact, rel=1e-6)
    assert c.normalized["threat"] == pytest.approx(c.raw["threat"] / (D * 2.0))
    # Segments outside every threat radius cost nothing; a path through both adds segment by segment.
    assert cm.evaluate(path([0, 6], [4, 10])).raw["threat"] == 0.0
    p = path([0, 0], [10, 0], [10, 10])
    expected = sum(midpoint_mean(field, p[i], p[i + 1], cm.sample_spacing) for i in range(2))
    assert cm.evaluate(p).raw["threat"] == pytest.approx(expected, rel=1e-12)


def test_obstacle_and_no_fly_ramps():
    s = scenario(vehicle={"radius": 0.25}, obstacles=[{"type": "box", "min": [2, 4], "max": [8, 5]}],
                 no_fly=[{"type": "circle", "center": [5, 8.5], "radius": 0.5}])
    cm = CostModel(s, weights=Weights(obstacle=1), influence=2.0, sample_spacing=0.05)
    # Parallel to the box's bottom face (y = 4) over its length: clearance = gap - vehicle radius.
    for y, ramp in [(3.25, 0.75), (3.5, 0.875), (2.0, 0.125), (1.5, 0.0), (0.5, 0.0)]:
        c = cm.evaluate(path([2, y], [8, y]))
        clearance = 4 - y - 0.25
        assert ramp == pytest.approx(max(0.0, 1 - clearance / 2.0))
        assert c.raw["obstacle"] == pytest.approx(6 * ramp, abs=1e-12)
        assert c.normalized["obstacle"] == pytest.approx(6 * ramp / D)
        assert c.violations["collision"] == 0.0
    contact = cm.evaluate(path([2, 3.75], [8, 3.75]))  # the vehicle's surface touches the face
    assert contact.raw["obstacle"] == pytest.approx(6.0) and contact.violations["collision"] == 0.0
    # Against the round no-fly zone: a chord at distance 1 from its centre, exact ramp along it.
    a, b = np.array([3.0, 7.5]), np.array([7.0, 7.5])
    c = cm.evaluate(path(a, b))

    def ramp_nf(p):
        return np.clip(1 - (np.linalg.norm(p - [5, 8.5], axis=1) - 0.5 - 0.25) / 2.0, 0, 1)

    assert c.raw["no_fly"] == pytest.approx(midpoint_mean(ramp_nf, a, b, cm.sample_spacing), rel=1e-12)
    assert c.normalized["no_fly"] == pytest.approx(c.raw["no_fly"] / D)


def test_collision_depth_violations():
    s = scenario(obstacles=[{"type": "box", "min": [2, 4], "max": [8, 5]}], no_fly=[{"type": "annulus", "center": [5, 8], "r_inner": 0.5, "r_outer": 1.5}])
    cm = CostModel(s, influence=2.0, sample_spacing=0.05)
    through = cm.evaluate(path([0, 4.3], [10, 4.3]))  # 0.3 deep at the face y = 4
    assert through.violations["collision"] == pytest.approx(0.3 / 2.0)
    assert through.raw["obstacle"] == pytest.approx(midpoint_mean(lambda p: np.clip(1 - cm.scenario.obstacle_sdf(p) / 2.0, 0, 1), [0, 4.3], [10, 4.3], 0.05))
    assert through.penalty == pytest.approx(PENALTY_WEIGHT * 0.15) and not through.feasible
    ring = cm.evaluate(path([5, 5.5], [5, 7.0]))  # ends 0.5 deep in the ring (r = 1, mid-ring)
    assert ring.violations["no_fly"] == pytest.approx(0.5 / 2.0) and ring.violations["collision"] == 0.0
    # The depth of a path is the deepest sample over all its segments, waypoints included.
    both = cm.evaluate(path([0, 4.3], [10, 4.3], [5, 7.0]))
    assert both.violations["collision"] == pytest.approx(0.15)


@pytest.mark.parametrize("course, dev, norm", [(350, 0, 0), (355, 5, 0), (0, 10, 0), (8, 18, 0.1), (50, 60, 0.625), (80, 90, 1.0),
                                               (180, 170, 1.0), (300, 50, 0.5), (270, 80, 0.875), (340, 10, 0)])
def test_attack_trapezoid(course, dev, norm):
    # Required final course 350 deg (clockwise from north), tolerance 10 deg; full cost at 90 deg.
    s = scenario(goal={"position": [10, 10], "attack_course_deg": 350})
    cm = CostModel(s, weights=Weights(attack=1))
    rad = math.radians(course)
    last = np.array([10, 10]) - 3 * np.array([math.sin(rad), math.cos(rad)])
    c = cm.evaluate(path([0, 0], last, [10, 10]))
    dev_want = min(abs(course - 350), 360 - abs(course - 350))
    assert dev == dev_want
    assert c.raw["attack"] == pytest.approx(math.radians(dev))
    assert c.normalized["attack"] == pytest.approx(norm)
    assert c.weighted["attack"] == pytest.approx(norm)
    assert c.violations["attack"] == pytest.approx(math.radians(max(0.0, dev - 10)))


def test_attack_uses_the_last_horizontal_segment_and_zero_without_a_requirement():
    s = scenario3(goal={"position": [100, 0, 200], "attack_course_deg": 90, "attack_tolerance_deg": 0})
    cm = CostModel(s, weights=Weights(attack=1))
    c = cm.evaluate(path([0, 0, 150], [100, 0, 150], [100, 0, 200]))  # heading east, then straight up
    assert c.raw["attack"] == pytest.approx(0.0, abs=1e-12) and c.normalized["attack"] == 0.0
    north = cm.evaluate(path([0, 0, 200], [100, -50, 200], [100, 0, 200]))
    assert north.normalized["attack"] == pytest.approx(1.0) and north.violations["attack"] == pytest.approx(math.pi / 2)
    free = CostModel(scenario3())
    assert free.evaluate(path([0, 0, 200], [100, -50, 200], [100, 0, 200])).raw["attack"] == 0.0


def test_climb_dive_and_altitude_band_violations():
    cm = CostModel(scenario3())
    climb = cm.evaluate(path([0, 0, 200], [10, 0, 200 + 10 * math.tan(math.radians(60))], [100, 0, 200]))
    assert climb.violations["climb"] == pytest.approx(math.radians(60 - 45), abs=1e-9)  # the dive after it is < 30 deg
    dive = cm.evaluate(path([0, 0, 200], [50, 0, 200], [60, 0, 200 - 10 * math.tan(math.radians(40))], [100, 0, 200]))
    assert dive.violations["climb"] == pytest.approx(math.radians(40 - 30), abs=1e-9)
    both = cm.evaluate(path([0, 0, 200], [0, 0, 260], [0, 0, 200], [100, 0, 200]))  # vertical up and down
    assert both.violations["climb"] == pytest.approx(math.radians(90 - 45) + math.radians(90 - 30))
    low = cm.evaluate(path([0, 0, 200], [50, 0, 15], [100, 0, 200]))
    assert low.violations["altitude"] == pytest.approx((50 - 15) / (400 - 50))
    high = cm.evaluate(path([0, 0, 200], [50, 0, 470], [100, 0, 200]))
    assert high.violations["altitude"] == pytest.approx((470 - 400) / (400 - 50))
    ok = cm.evaluate(path([0, 0, 200], [50, 0, 225], [100, 0, 200]))  # 26.6 deg up and down
    assert all(ok.violations[k] == 0.0 for k in VIOLATIONS) and ok.feasible


def _random_world_and_paths(seed: int):
    rng = np.random.default_rng(seed)
    s = scenario(
        vehicle={"radius": 0.1, "max_turn_deg": 60},
        goal={"position": [10, 10], "attack_course_deg": 45},
        obstacles=[{"type": "circle", "center": [3, 6], "radius": 1}, {"type": "prism", "vertices": [[6, 2], [8, 2], [8, 4]]}],
        no_fly=[{"type": "annulus", "center": [6, 7], "r_inner": 0.5, "r_outer": 1.2}],
        threats=[{"kind": "sam", "position": [5, 5], "radius": 2, "intensity": 1.5}],
    )
    paths = [np.vstack([[0, 0], rng.uniform(0, 10, (int(rng.integers(0, 8)), 2)), [10, 10]]) for _ in range(25)]
    paths += [np.array([[0.0, 0.0]]), np.array([[0.0, 0.0], [0.0, 0.0], [10.0, 10.0]])]
    return s, paths


def test_evaluate_batch_equals_evaluate_one_by_one():
    s, paths = _random_world_and_paths(0)
    cm = CostModel(s)
    batch = cm.evaluate_batch(paths)
    objectives = cm.objective_batch(paths)
    assert len(batch) == len(paths)
    for p, b, obj in zip(paths, batch, objectives, strict=True):
        one = cm.evaluate(p)
        for part in ("raw", "normalized", "weighted", "violations"):
            assert getattr(b, part).keys() == getattr(one, part).keys()
            np.testing.assert_allclose(list(getattr(b, part).values()), list(getattr(one, part).values()), rtol=1e-12, atol=1e-15)
        assert b.total == pytest.approx(one.total, rel=1e-12, abs=1e-15) and b.penalty == pytest.approx(one.penalty, rel=1e-12, abs=1e-15)
        assert obj == pytest.approx(one.objective, rel=1e-12, abs=1e-15) and b.saturated == one.saturated
    assert cm.evaluate_batch([]) == []
    # terms add up: total = sum of weighted = weights . normalized
    for b in batch:
        assert b.total == pytest.approx(sum(b.weighted.values()))
        assert b.total == pytest.approx(float(np.dot(cm.weights.as_array(), [b.normalized[t] for t in TERMS])))


_simplex = st.lists(st.floats(0.0, 1.0, allow_nan=False), min_size=7, max_size=7).filter(lambda w: sum(w) > 1e-3)


@settings(derandomize=True, deadline=None)
@given(w1=_simplex, w2=_simplex, alpha=st.floats(0.0, 1.0), seed=st.integers(0, 3))
def test_cost_is_linear_in_the_weights(w1, w2, alpha, seed):
    s, paths = _random_world_and_paths(seed)
    paths = paths[:6]
    a, b = Weights.from_array(w1), Weights.from_array(w2)
    mix = Weights.from_array(alpha * a.as_array() + (1 - alpha) * b.as_array())  # still sums to 1
    base = CostModel(s)
    ca, cb, cm = (base.with_weights(w).evaluate_batch(paths) for w in (a, b, mix))
    for x, y, z in zip(ca, cb, cm, strict=True):
        assert z.total == pytest.approx(alpha * x.total + (1 - alpha) * y.total, rel=1e-9, abs=1e-12)
        assert z.normalized == x.normalized == y.normalized  # the terms do not depend on the weights ...
        assert z.penalty == x.penalty == y.penalty  # ... nor do the violations
        for t in TERMS:
            assert z.weighted[t] == pytest.approx(getattr(mix, t) * z.normalized[t], rel=1e-12, abs=1e-15)


def test_weights_normalise_and_validate():
    w = Weights(length=2, turn=2)
    assert (w.length, w.turn, w.threat) == (0.5, 0.5, 0.0)
    assert sum(Weights.paper_default().as_array()) == pytest.approx(1.0)
    assert np.allclose(Weights().as_array(), 1 / 7)
    with pytest.raises(ValueError, match="weights.turn"):
        Weights(turn=-1)
    with pytest.raises(ValueError, match="unknown term"):
        Weights.from_dict({"lenght": 1})


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_segment_clearance_bound_holds_and_is_exact_at_the_samples(seed):
    """The clearance bound that pruning decides shortcuts by: ``min(low, influence) - gap`` never exceeds
    the segment's true clearance (dense exact SDF), and ``low`` is the exact smallest sampled value
    wherever it is below ``influence``."""
    rng = np.random.default_rng(seed)
    s = scenario(obstacles=[{"type": "circle", "center": [3, 6], "radius": 1.0},
                            {"type": "box", "min": [6, 2], "max": [8, 4]}],
                 no_fly=[{"type": "circle", "center": [7, 8], "radius": 0.8}])
    cost = CostModel(s)
    a, b = rng.uniform(0, 10, (5, 2)), rng.uniform(0, 10, (5, 2))
    raw, viol, (low, gap) = cost.segment_terms(a, b, clearance=True)
    plain = cost.segment_terms(a, b)
    assert np.array_equal(raw, plain[0]) and np.array_equal(viol, plain[1])
    t = np.linspace(0.0, 1.0, 4001)[:, None]
    for k in range(5):
        dense = s.clearance(a[k] + t * (b[k] - a[k])).min()  # at or above the true minimum
        assert min(low[k], cost.influence) - gap[k] <= dense + 1e-12
        length = np.linalg.norm(b[k] - a[k])
        m = round(length / (2 * gap[k]))  # the samples: midpoints of m equal pieces, and both ends
        u = np.r_[(np.arange(m) + 0.5) / m, 0.0, 1.0][:, None]
        sampled = s.clearance(a[k] + u * (b[k] - a[k])).min()
        if sampled < cost.influence:
            assert low[k] == pytest.approx(sampled, abs=1e-12)
        else:
            assert low[k] >= cost.influence
    assert np.all(gap <= 0.5 * cost.sample_spacing + 1e-12)
