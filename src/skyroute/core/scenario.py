"""The planning problem as data: bounds, start, goal, vehicle, obstacles, no-fly zones, threats, terrain.

A ``Scenario`` is frozen and validated on construction. It is also the file format (TOML, JSON or
YAML with the same fields, see ``skyroute.io``), so a field path in an error message (e.g.
``obstacles[2].radius``) is exactly the key the user has to edit.
"""

from __future__ import annotations

import math
from functools import cached_property
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator

from ..errors import ScenarioError
from ..limits import LENGTH_MIN_M
from .distance import union_sdf
from .fields import FiniteFloat, NonNegFloat, PositiveFloat
from .fields import FrozenModel as _Model
from .geometry import AnyShape, Shape
from .terrain import DEM_GRID as DEM_GRID
from .terrain import Hill as Hill
from .terrain import Terrain as Terrain
from .vehicle import GRAVITY as GRAVITY
from .vehicle import AltitudeBand as AltitudeBand
from .vehicle import Vehicle as Vehicle

Vec = tuple[FiniteFloat, ...]


class Bounds(_Model):
    """The flyable box (m); its number of coordinates (2 or 3) fixes the world's dimension.

    ``margin`` (m) is the influence distance of the boundary fence: the cost model charges the side walls
    of the box (x and y; the floor and ceiling are left to the altitude band) the same clearance ramp as
    an obstacle, 1 at the wall and 0 at ``margin`` inside. Default (None): the obstacle influence
    distance of the cost model; 0 turns the fence off.
    """

    min: Vec = Field(min_length=2, max_length=3)
    max: Vec = Field(min_length=2, max_length=3)
    margin: NonNegFloat | None = None

    @model_validator(mode="after")
    def _check(self):
        if len(self.min) != len(self.max):
            raise ValueError("min and max must have the same number of coordinates (2 for 2D, 3 for 3D)")
        if any(lo >= hi for lo, hi in zip(self.min, self.max, strict=True)):
            raise ValueError(f"every min coordinate must be below max, got min={list(self.min)} max={list(self.max)}")
        small = [hi - lo for lo, hi in zip(self.min, self.max, strict=True) if hi - lo < LENGTH_MIN_M]
        if small:
            raise ValueError(f"the world is {small[0]:.3g} m across on one axis, below {LENGTH_MIN_M} m; give bounds in metres")
        return self

    @property
    def dim(self) -> int:
        return len(self.min)

    @property
    def lo(self) -> np.ndarray:
        return np.asarray(self.min, float)

    @property
    def hi(self) -> np.ndarray:
        return np.asarray(self.max, float)


class Start(_Model):
    """Start ``position`` (m) and optional initial ``course_deg`` (clockwise from north)."""

    position: Vec = Field(min_length=2, max_length=3)
    course_deg: FiniteFloat | None = None


class Goal(_Model):
    """Goal ``position`` (m), optional required final course and tolerance (deg), optional linear ``velocity`` (m/s)."""

    position: Vec = Field(min_length=2, max_length=3)
    attack_course_deg: FiniteFloat | None = None
    attack_tolerance_deg: Annotated[float, Field(ge=0, le=180, allow_inf_nan=False)] = 10.0
    velocity: Vec | None = Field(default=None, min_length=2, max_length=3)


class Threat(_Model):
    """A threat: ``kind`` radar | jammer | sam | gun, ``position`` (m), ``radius`` of effect (m), ``intensity``."""

    kind: Literal["radar", "jammer", "sam", "gun"]
    position: Vec = Field(min_length=2, max_length=3)
    radius: PositiveFloat
    intensity: PositiveFloat = 1.0
    name: str | None = None

    def label(self, index: int | None = None) -> str:
        return f"{self.kind} '{self.name}'" if self.name else f"{self.kind} #{index}"


class Origin(_Model):
    """Geodetic origin of the local ENU frame (export, ``geodetic`` positions, DEM): degrees, metres AMSL."""

    lat: Annotated[float, Field(ge=-90, le=90, allow_inf_nan=False)]
    lon: Annotated[float, Field(ge=-180, le=180, allow_inf_nan=False)]
    alt_amsl: FiniteFloat = 0.0


class Event(_Model):
    """Something the planner does not know before take-off (flight rehearsal, ``skyroute fly``).

    ``kind`` obstacle | no_fly carries a ``shape``; kind threat carries a ``threat``. It appears at
    ``appear_s`` (s after take-off; default 0) and, with ``hidden = true``, is only perceived once within
    sensor range. ``velocity`` (m/s) moves it linearly from t = 0 (shapes with a centre or base only).
    """

    kind: Literal["obstacle", "no_fly", "threat"]
    shape: AnyShape | None = None
    threat: Threat | None = None
    appear_s: NonNegFloat = 0.0
    hidden: bool = False
    velocity: Vec | None = Field(default=None, min_length=2, max_length=3)
    name: str | None = None

    @model_validator(mode="after")
    def _check(self):
        if self.kind == "threat":
            if self.threat is None or self.shape is not None:
                raise ValueError("a threat event needs a `threat` table (kind, position, radius) and no `shape`")
        elif self.shape is None or self.threat is not None:
            raise ValueError(f"an {self.kind} event needs a `shape` table (type, ...) and no `threat`")
        if self.velocity is not None and self.shape is not None and not any(hasattr(self.shape, a) for a in ("center", "base")):
            raise ValueError(f"a moving event needs a shape with a centre (circle, sphere, cylinder, cone, ellipsoid, annulus), not a {self.shape.type}")
        return self

    def label(self, index: int | None = None) -> str:
        inner = self.threat.label(index) if self.threat is not None else self.shape.label(index)
        return f"event '{self.name}'" if self.name else f"{self.kind} event {inner}"

    def shape_at(self, t: float):
        """The event's shape moved to time ``t`` (s); the shape itself when it does not move."""
        if self.velocity is None or self.shape is None:
            return self.shape
        v = np.asarray(self.velocity, float)
        attr = "center" if hasattr(self.shape, "center") else "base"
        c = np.asarray(getattr(self.shape, attr), float)
        moved = c + t * v[: len(c)] if len(v) >= len(c) else c + t * np.r_[v, np.zeros(len(c) - len(v))]
        return self.shape.model_copy(update={attr: tuple(float(x) for x in moved)})

    def threat_at(self, t: float):
        """The event's threat moved to time ``t`` (s)."""
        if self.velocity is None or self.threat is None:
            return self.threat
        p = np.asarray(self.threat.position, float)
        v = np.asarray(self.velocity, float)[: len(p)]
        return self.threat.model_copy(update={"position": tuple(float(x) for x in p + t * v)})


class Scenario(_Model):
    """A validated, frozen planning problem (local ENU frame, metres)."""

    name: str = "scenario"
    bounds: Bounds
    start: Start
    goal: Goal
    vehicle: Vehicle = Vehicle()
    obstacles: tuple[AnyShape, ...] = ()
    no_fly: tuple[AnyShape, ...] = ()
    threats: tuple[Threat, ...] = ()
    terrain: Terrain | None = None
    origin: Origin | None = None
    events: tuple[Event, ...] = ()

    def __init__(self, **data):
        # Direct construction reports like file loading: one ScenarioError naming the field.
        try:
            super().__init__(**data)
        except ScenarioError:
            raise
        except ValidationError as exc:
            from .validation import scenario_error

            raise scenario_error(exc, data) from None

    @model_validator(mode="after")
    def _check_world(self):
        dim = self.bounds.dim
        lo, hi = self.bounds.lo, self.bounds.hi
        for key, point in (("start.position", self.start.position), ("goal.position", self.goal.position)):
            if len(point) != dim:
                raise ScenarioError(f"has {len(point)} coordinates but bounds are {dim}D; give {dim} coordinates", field=key)
            p = np.asarray(point)
            if np.any(p < lo) or np.any(p > hi):
                raise ScenarioError(f"{list(point)} lies outside bounds {list(self.bounds.min)}..{list(self.bounds.max)}; move it inside", field=key)
        if self.goal.velocity is not None and len(self.goal.velocity) != dim:
            raise ScenarioError(f"needs {dim} components in a {dim}D world", field="goal.velocity")
        for group in ("obstacles", "no_fly"):
            for i, shape in enumerate(getattr(self, group)):
                if dim not in shape.dims:
                    hint = {"sphere": "circle", "cylinder": "circle", "circle": "sphere or cylinder", "cone": "circle", "mesh": "prism"}
                    raise ScenarioError(
                        f"a {shape.type} is a {shape.dims[0]}D shape but bounds are {dim}D; use a {hint.get(shape.type, 'shape of matching dimension')}",
                        field=f"{group}[{i}]",
                    )
                for attr in ("min", "max", "center", "base"):
                    v = getattr(shape, attr, None)
                    if shape.type in ("box", "ellipsoid") and v is not None and len(v) not in (dim, 2):
                        raise ScenarioError(f"{attr} has {len(v)} coordinates in a {dim}D world", field=f"{group}[{i}].{attr}")
                if shape.type == "ellipsoid" and len(shape.center) != dim:
                    raise ScenarioError(f"center has {len(shape.center)} coordinates in a {dim}D world", field=f"{group}[{i}].center")
        for i, ev in enumerate(self.events):
            if ev.shape is not None and dim not in ev.shape.dims:
                raise ScenarioError(f"a {ev.shape.type} is a {ev.shape.dims[0]}D shape but bounds are {dim}D", field=f"events[{i}].shape")
            if ev.velocity is not None and len(ev.velocity) != dim:
                raise ScenarioError(f"needs {dim} components in a {dim}D world", field=f"events[{i}].velocity")
            if ev.shape is not None and ev.velocity is None:
                d = float(ev.shape.sdf(self.goal_point[None])[0])
                if d < self.vehicle.radius:
                    raise ScenarioError(f"covers the goal {list(self.goal.position)}, which could never be reached; move it", field=f"events[{i}].shape")
        for i, threat in enumerate(self.threats):
            if len(threat.position) not in (2, dim):
                raise ScenarioError(f"has {len(threat.position)} coordinates in a {dim}D world", field=f"threats[{i}].position")
        if dim == 2:
            if self.vehicle.altitude is not None:
                raise ScenarioError("an altitude band only applies to 3D worlds; remove it or give 3D bounds", field="vehicle.altitude")
            if self.terrain is not None:
                raise ScenarioError("terrain only applies to 3D worlds; remove it or give 3D bounds", field="terrain")
        if self.terrain is not None and self.terrain.grid is not None:
            x, y, _ = self.terrain.grid
            if x[0] > lo[0] or x[-1] < hi[0] or y[0] > lo[1] or y[-1] < hi[1]:
                raise ScenarioError(
                    f"the heightmap covers x {x[0]:g}..{x[-1]:g}, y {y[0]:g}..{y[-1]:g} but the bounds reach "
                    f"x {lo[0]:g}..{hi[0]:g}, y {lo[1]:g}..{hi[1]:g}; extend the heightmap or shrink the bounds",
                    field="terrain.file")
        self._check_free()
        self._check_reachable()
        return self

    def _check_free(self) -> None:
        r = self.vehicle.radius
        for key, point in (("start.position", self.start.position), ("goal.position", self.goal.position)):
            p = np.asarray(point, float)[None, :]
            for group, fix in (("obstacles", "move it or reduce vehicle.radius"), ("no_fly", "move it out of the zone")):
                for i, shape in enumerate(getattr(self, group)):
                    d = float(shape.sdf(p)[0])
                    if d < r:
                        what = "inside" if d < 0 else f"within the vehicle radius ({r} m) of"
                        raise ScenarioError(
                            f"{list(point)} lies {what} {shape.label(i)} ({group}[{i}]); {fix}", field=key
                        )
            if self.terrain is not None:
                agl = float(p[0, 2] - self.terrain.height(p)[0])
                if agl < r:
                    raise ScenarioError(f"{list(point)} lies below the terrain (AGL {agl:.1f} m); raise it", field=key)

    def _check_reachable(self) -> None:
        if self.bounds.dim != 3:
            return
        s, g = np.asarray(self.start.position), np.asarray(self.goal.position)
        dz, dh = g[2] - s[2], float(np.linalg.norm(g[:2] - s[:2]))
        for limit, sign, name in ((self.vehicle.max_climb_deg, 1, "max_climb_deg"), (self.vehicle.max_dive_deg, -1, "max_dive_deg")):
            if sign * dz > 0 and limit == 0:
                raise ScenarioError(
                    f"is 0 but the goal is {abs(dz):.1f} m {'higher' if sign > 0 else 'lower'} than the start; allow a positive angle",
                    field=f"vehicle.{name}",
                )
        if self.vehicle.max_range is not None:
            straight = float(np.hypot(dh, dz))
            if self.vehicle.max_range < straight:
                raise ScenarioError(
                    f"{self.vehicle.max_range} m is shorter than the straight start-goal distance {straight:.1f} m; raise it",
                    field="vehicle.max_range",
                )

    # ---- derived, read-only views ------------------------------------------------------------

    @property
    def dim(self) -> int:
        """2 or 3."""
        return self.bounds.dim

    @property
    def start_point(self) -> np.ndarray:
        return np.asarray(self.start.position, float)

    @property
    def goal_point(self) -> np.ndarray:
        return np.asarray(self.goal.position, float)

    @property
    def straight_distance(self) -> float:
        """Straight-line start-goal distance d_sg (m)."""
        return float(np.linalg.norm(self.goal_point - self.start_point))

    @property
    def zlim(self) -> tuple[float, float]:
        return (self.bounds.min[2], self.bounds.max[2]) if self.dim == 3 else (-math.inf, math.inf)

    def model_copy(self, *, update=None, deep: bool = False) -> Scenario:
        """Pydantic's copy, without the values cached from the fields (``update`` may change them)."""
        out = super().model_copy(update=update, deep=deep)
        out.__dict__.pop("feature_size", None)
        return out

    @cached_property  # it walks every shape's box, and every stage of a refinement reads it
    def feature_size(self) -> float:
        """A length (m) below which the world has no detail: the smallest shape extent, else the world extent."""
        sizes = []
        for s in (*self.obstacles, *self.no_fly):
            lo, hi = s.aabb(self.dim, self.zlim)
            sizes.append(float(np.min((hi - lo)[:2])))
        extent = float(np.min(self.bounds.hi[:2] - self.bounds.lo[:2]))
        return min(sizes + [extent])

    def obstacle_sdf(self, points: np.ndarray, cap: float | None = None, surface: tuple | None = None) -> np.ndarray:
        """Signed distance (m) to the nearest obstacle (terrain included), (n,); exact below ``cap``.
        ``surface``: the points' ``terrain.surface``, if the caller has it."""
        # The ground first: costly shapes then skip the points it is already nearer than.
        ground = None if self.terrain is None else self.terrain.sdf(points, surface)
        return union_sdf(self.obstacles, points, cap, self.zlim, start=ground)

    def no_fly_sdf(self, points: np.ndarray, cap: float | None = None) -> np.ndarray:
        """Signed distance (m) to the nearest no-fly zone, (n,); exact below ``cap``."""
        return union_sdf(self.no_fly, points, cap, self.zlim)

    def clearance(self, points: np.ndarray, cap: float | None = None) -> np.ndarray:
        """Distance (m) from the vehicle's surface to anything it must not touch (obstacles and no-fly zones)."""
        return np.minimum(self.obstacle_sdf(points, cap), self.no_fly_sdf(points, cap)) - self.vehicle.radius

    def boundary_distance(self, points: np.ndarray) -> np.ndarray:
        """Horizontal distance (m) from each point (n, dim) to the nearest side wall of the bounds, (n,).

        Positive inside, negative outside (the distance to the x-y rectangle's edges, not to the floor or
        ceiling: those belong to the altitude band).
        """
        p = np.asarray(points, float).reshape(-1, self.dim)
        lo, hi = self.bounds.lo, self.bounds.hi
        # Column arithmetic: a row-wise min over (n, 2) was the slowest step of a 3D lattice's edge costs.
        x, y = p[:, 0], p[:, 1]
        return np.minimum(np.minimum(x - lo[0], hi[0] - x), np.minimum(y - lo[1], hi[1] - y))

    def altitude_agl(self, points: np.ndarray) -> np.ndarray:
        """Altitude (m) above ground (terrain) or above z = 0, for 3D points."""
        p = np.asarray(points, float)
        return p[:, 2] - (self.terrain.height(p) if self.terrain is not None else 0.0)

    def all_shapes(self) -> list[tuple[str, int, Shape]]:
        return [("obstacles", i, s) for i, s in enumerate(self.obstacles)] + [("no_fly", i, s) for i, s in enumerate(self.no_fly)]
