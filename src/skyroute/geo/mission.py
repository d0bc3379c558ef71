"""A flyable mission from a trajectory: the waypoints that matter, acceptance radii, take-off and the end.

A refined trajectory has a sample every few metres; a flight stack wants the turn points. ``decimate``
keeps the samples a Ramer-Douglas-Peucker pass needs to stay within a cross-track ``tolerance`` (m) of
the trajectory (the turn points), then adds samples so that no leg is longer than ``max_spacing``.
Each waypoint's acceptance radius is where a vehicle with turn radius R starts its turn through the
waypoint's heading change dpsi: R tan(dpsi / 2), the tangent point of the turn arc.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

G = 9.80665  # m/s^2
DEFAULT_BANK_DEG = 30.0  # a fixed wing's bank when the scenario states no turn limit
SAMPLES_PER_LEG = 12  # default longest leg, in trajectory samples
MAV_CMD = {"waypoint": 16, "rtl": 20, "land": 21, "takeoff": 22}


def decimate(points, tolerance: float, max_spacing: float) -> np.ndarray:
    """Indices of ``points`` (n, d) to keep: endpoints, turn points within ``tolerance`` (m), legs <= ``max_spacing`` (m)."""
    p = np.asarray(points, float)
    n = len(p)
    keep = np.zeros(n, bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:  # iterative RDP: recursion depth would follow the sample count
        a, b = stack.pop()
        if b - a < 2:
            continue
        seg = p[b] - p[a]
        rel = p[a + 1 : b] - p[a]
        L2 = float(seg @ seg)
        if L2 > 0:
            t = np.clip(rel @ seg / L2, 0.0, 1.0)
            d = np.linalg.norm(rel - t[:, None] * seg, axis=1)
        else:
            d = np.linalg.norm(rel, axis=1)
        k = int(np.argmax(d))
        if d[k] > tolerance:
            m = a + 1 + k
            keep[m] = True
            stack += [(a, m), (m, b)]
    idx = list(np.flatnonzero(keep))
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
    out = [idx[0]]
    for a, b in zip(idx[:-1], idx[1:], strict=True):
        legs = int(math.ceil((s[b] - s[a]) / max_spacing - 1e-9))
        for j in range(1, legs):  # the samples nearest evenly spaced arc lengths
            k = int(np.searchsorted(s, s[a] + j * (s[b] - s[a]) / legs))
            if a < k < b and k != out[-1]:
                out.append(k)
        out.append(b)
    return np.asarray(out, int)


def turn_radius(vehicle) -> float:
    """The vehicle's turn radius (m): ``min_turn_radius``, else v^2/(g tan(max_bank_deg)); multirotors 0."""
    r = float(getattr(vehicle, "min_turn_radius", 0.0) or 0.0)
    bank = getattr(vehicle, "max_bank_deg", None)
    if bank:
        r = max(r, vehicle.speed**2 / (G * math.tan(math.radians(bank))))
    if r == 0.0 and getattr(vehicle, "kind", "fixed_wing") == "fixed_wing":
        r = vehicle.speed**2 / (G * math.tan(math.radians(DEFAULT_BANK_DEG)))
    return r


def acceptance_radii(points, radius: float, floor: float) -> np.ndarray:
    """Per waypoint (n, d): ``radius`` tan(dpsi/2) for heading change dpsi, within [floor, half the shorter leg]."""
    p = np.asarray(points, float)
    n = len(p)
    acc = np.full(n, floor)
    legs = np.linalg.norm(np.diff(p, axis=0), axis=1)
    for k in range(1, n - 1):
        u, v = p[k] - p[k - 1], p[k + 1] - p[k]
        cos = float(u @ v / max(np.linalg.norm(u) * np.linalg.norm(v), 1e-12))
        dpsi = math.acos(min(max(cos, -1.0), 1.0))
        lead = radius * math.tan(min(dpsi, math.radians(179)) / 2)
        acc[k] = max(floor, min(lead, 0.5 * min(legs[k - 1], legs[k])))
    return acc


@dataclass
class Mission:
    """Mission items in the local frame: ``(kind, xyz ENU m or None, params p1..p4)``, plus the home point."""

    home: np.ndarray  # ENU, on the ground below the start
    items: list[tuple[str, np.ndarray | None, tuple]] = field(default_factory=list)
    kind: str = "fixed_wing"

    @property
    def n_waypoints(self) -> int:
        return sum(k == "waypoint" for k, _, _ in self.items)


def build_mission(waypoints, vehicle, *, home_z: float = 0.0, land_z: float = 0.0, end: str | None = None,
                  tolerance: float = 1.0, max_spacing: float | None = None) -> Mission:
    """Take-off at the start, the decimated waypoints with acceptance radii, then RTL or a landing at the goal.

    ``waypoints`` (n, 3) ENU m; ``home_z``, ``land_z`` the ground heights (m) below start and goal;
    ``end`` rtl | land (default: rtl for a fixed wing, land for a multirotor); ``max_spacing`` (m)
    defaults to twelve median trajectory sample spacings, so that a straight leg keeps fewer than one
    waypoint per ten samples.
    """
    w = np.asarray(waypoints, float)
    kind = getattr(vehicle, "kind", "fixed_wing")
    end = end or ("rtl" if kind == "fixed_wing" else "land")
    if end not in ("rtl", "land"):
        from ..errors import ScenarioError

        raise ScenarioError(f"must be rtl or land, got {end!r}", field="end")
    steps = np.linalg.norm(np.diff(w, axis=0), axis=1)
    if max_spacing is None:
        max_spacing = SAMPLES_PER_LEG * float(np.median(steps[steps > 0])) if np.any(steps > 0) else 1.0
    keep = decimate(w, tolerance, max_spacing)
    pts = w[keep]
    floor = max(float(getattr(vehicle, "radius", 0.0)), 1.0)
    acc = acceptance_radii(pts, turn_radius(vehicle), floor)
    m = Mission(home=np.r_[w[0, :2], home_z], kind=kind)
    pitch = 15.0 if kind == "fixed_wing" else 0.0  # PX4/ArduPilot fixed-wing minimum take-off pitch (deg)
    m.items.append(("takeoff", pts[0], (pitch, 0.0, 0.0, math.nan)))
    for p, a in zip(pts, acc, strict=True):
        m.items.append(("waypoint", p, (0.0, float(a), 0.0, math.nan)))
    if end == "land":
        m.items.append(("land", np.r_[pts[-1, :2], land_z], (0.0, 0.0, 0.0, math.nan)))
    else:
        m.items.append(("rtl", None, (0.0, 0.0, 0.0, 0.0)))
    return m
