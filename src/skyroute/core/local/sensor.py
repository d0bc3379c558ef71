"""A range sensor with brief faults and Paper B's expanded-influence dead reckoning (Sec. 4, Eqs. 5-6).

Distance metric: the surface-to-surface clearance ``rho = sdf(q) - vehicle.radius`` (exact SDFs), the
one metric of ``core.local``. Paper B's numbers (fault 4.5 m away, 0.5 m later inside rho_B = 4.0;
2.446 m "not detected" by a 2 m sensor) compare one distance directly against every radius, so its
"rho_B + r" remark is read as the same radius measured from the surface.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..params import Interval, Options, Param, Parametrized, TimeIntervals
from ._stepper import Body, EventKind, Perception, SensorSession


class Sensor(Parametrized):
    """Detection range with fault intervals; during a fault, optional dead reckoning of remembered obstacles.

    Obstacles are seen whole when their clearance is within the current range (``detection_range``
    normally, ``fault_range`` inside a fault interval); no-fly zones and terrain are map data, always
    known. At every good reading the sensor remembers the obstacles it sees (their position, i.e. their
    shape, and their distance ``d``). During a fault, with ``dead_reckoning``:

    - a remembered obstacle is inside the expanded influence range when the clearance from the
      dead-reckoned position to the remembered obstacle is ``<= expanded_radius`` (rho_B). With
      perfect odometry that distance is exact, and it is never below ``d - l`` (Eq. 5) because the
      UAV cannot close in faster than it flies.
    - ``"flown"`` (Paper B Eq. 6): inside that range the repulsion uses ``rho = d - l``, where
      ``l = v*dt + a*dt**2/2`` is the distance flown since the last good reading (v = vehicle speed,
      a = ``acceleration``, dt = time since that reading). rho falls the longer the fault lasts, so the
      repulsion grows and drives the UAV out; it is floored at ``min_distance`` and never exceeds
      the dead-reckoned clearance. The influence radius is rho_B.
    - ``"position"``: the repulsion uses the dead-reckoned clearance itself, with influence radius rho_B.
    - ``None``: no rule (the "traditional" method): only obstacles within ``fault_range`` are seen.

    Parameters
    ----------
    detection_range : float, default 6.0
        Normal maximum detection distance chi_G (m); ``inf`` for an unlimited sensor.
    fault_range : float, default 2.0
        Maximum detection distance during a fault chi_B (m).
    faults : sequence of (start_s, end_s), default ()
        Fault intervals in simulated seconds, ``0 <= start_s < end_s``; a fault holds on [start_s, end_s).
    expanded_radius : float, default 4.0
        Expanded influence radius rho_B (m) for remembered obstacles during a fault.
    dead_reckoning : {"flown", "position", None}, default "flown"
    acceleration : float, default 0.0
        a in ``l = v*dt + a*dt**2/2`` (m/s^2); the simulation flies at constant speed.
    min_distance : float, default 0.25
        Floor (m) of ``d - l``, which would otherwise reach 0 and make the repulsion infinite.

    References: Paper B (MATEC Web Conf. 336, 07006, 2021), Sec. 4 and Table 5.
    """

    PARAMS = {
        "detection_range": Param(Interval(float, 0, None), search=(2.0, 20.0), doc="m"),
        "fault_range": Param(Interval(float, 0, None, closed="left"), doc="m"),
        "faults": Param(TimeIntervals(), doc="(start_s, end_s) pairs"),
        "expanded_radius": Param(Interval(float, 0, None), search=(2.0, 10.0), doc="m"),
        "dead_reckoning": Param(Options(("flown", "position", None))),
        "acceleration": Param(Interval(float, -1e3, 1e3, closed="both"), doc="m/s^2"),
        "min_distance": Param(Interval(float, 0, None), doc="m"),
    }

    def __init__(
        self,
        detection_range: float = 6.0,
        fault_range: float = 2.0,
        faults: Sequence[tuple[float, float]] = (),
        expanded_radius: float = 4.0,
        dead_reckoning: str | None = "flown",
        acceleration: float = 0.0,
        min_distance: float = 0.25,
    ):
        self.detection_range = detection_range
        self.fault_range = fault_range
        self.faults = TimeIntervals.normalise(faults)
        self.expanded_radius = expanded_radius
        self.dead_reckoning = dead_reckoning
        self.acceleration = acceleration
        self.min_distance = min_distance
        self._validate_params()

    def in_fault(self, t: float) -> bool:
        """Whether time ``t`` (s) lies in a fault interval."""
        return any(a <= t < b for a, b in self.faults)

    def session(self, bodies: tuple[Body, ...], radius: float, speed: float) -> SensorSession:
        """Per-run state (memory of the last good reading); the sensor itself is never mutated."""
        return _Session(self, bodies, radius, speed)


class _Session(SensorSession):
    def __init__(self, sensor: Sensor, bodies: tuple[Body, ...], radius: float, speed: float):
        self.sensor, self.bodies, self.radius, self.speed = sensor, bodies, radius, speed
        self.sensed = np.array([b.sensed for b in bodies], bool)
        self.memory_idx = np.zeros(0, int)  # obstacles seen at the last good reading
        self.memory_d = np.zeros(0)  # and their clearance d (m) then
        self.t_good = 0.0
        self.was_fault = False

    def perceive(self, t, q, dist, grad):
        s = self.sensor
        fault = s.in_fault(t)
        transition = None
        if fault != self.was_fault:
            transition = EventKind.FAULT_START if fault else EventKind.FAULT_END
            self.was_fault = fault
        reach = s.fault_range if fault else s.detection_range
        visible = ~self.sensed | (dist <= reach)
        rho = dist.copy()
        influence = np.full(len(dist), np.nan)
        if not fault:
            seen = np.flatnonzero(visible & self.sensed)
            self.memory_idx, self.memory_d, self.t_good = seen, dist[seen], t
        elif s.dead_reckoning is not None and self.memory_idx.size:
            m = self.memory_idx
            visible[m] = True
            influence[m] = s.expanded_radius
            if s.dead_reckoning == "flown":
                dt = t - self.t_good
                flown = self.speed * dt + 0.5 * s.acceleration * dt * dt
                dr = np.minimum(np.maximum(self.memory_d - flown, s.min_distance), dist[m])
                # Outside rho_B the true (dead-reckoned) clearance applies, which exerts no force there.
                rho[m] = np.where(dist[m] <= s.expanded_radius, dr, dist[m])
        idx = np.flatnonzero(visible)
        perception = Perception(
            idx, rho[idx], dist[idx], grad[idx], influence[idx], fault, float(reach),
            tuple(self.bodies[j] for j in idx), self.radius,
        )
        return perception, transition
