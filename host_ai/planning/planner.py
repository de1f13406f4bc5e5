"""The hybrid planner: straight line if clear, else the best parabola, else ERRT; then the path as
a dense polyline, its eta and the next velocity command.

One `HybridPlanner` serves all robots of a team: it keeps each robot's ERRT waypoint cache (by
robot id) across frames, and a seeded random generator so runs repeat. Every returned path is
clear as the polyline that is sent: segments are checked exactly, and a parabola is checked
with its clearances grown by the sagitta of its chords, so the sampled chords are clear too.

Rules it applies (documented in docs/host_ai.md): an obstacle's `r` is the clearance of the
robot's centre from the obstacle's centre, except for the obstacles a robot lists in `ignore`
(its own body when every robot is passed as an obstacle), which do not exist for it; defense
areas (grown by `defense_margin_m`) are forbidden unless the robot has `allow_defense_area` (the
goalkeeper); a batch's `zones` (rectangles the game state forbids: the opponents' half at a
kickoff, the defense areas' margins in STOP, the space in front of a penalty) are forbidden for
every robot that does not list them in `ignore_zones`; a start inside a forbidden region first leaves it by the shortest way (flag
`escaped`); a target inside one is replaced by the nearest free point (flag `target_blocked`;
method "none" if there is none).

`plan_batch` takes an optional `expired()` callable, asked between the stages of a batch and
before each robot's ERRT: when it answers True the batch is abandoned with `PlanningTimeout`
(the caller's time budget; the planner itself reads no clock).

It does not validate wire input (see `messages`) and does not avoid moving obstacles in time.
"""

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from host_ai.field import ROBOT_RADIUS_M, Field
from host_ai.planning.errt import ERRTSettings, WaypointCache, errt_path
from host_ai.planning.geometry import (
    PLANNER_SLACK_M,
    Scene,
    escape_point,
    polyline_length,
    resample_polylines,
)
from host_ai.planning.parabola import Parabolas, ParabolaSettings, best_parabolas
from host_ai.planning.trajectory import (
    bang_bang_time_s,
    profile_time_s,
    speed_profile,
    stoppable_speed_m_s,
    tangent_command,
)


class PlanningTimeout(RuntimeError):
    """The caller's `expired()` said stop; no plan of the batch is returned."""


@dataclass(frozen=True)
class Limits:
    v_max_m_s: float
    a_max_m_s2: float


@dataclass(frozen=True)
class PlanRobot:
    """One robot as a planning request names it: where it is, how fast, where it goes (the world
    model's view of a robot is host_ai.world.state.RobotState)."""

    robot_id: int
    pos: np.ndarray
    vel: np.ndarray
    target: np.ndarray
    allow_defense_area: bool = False
    ignore: tuple[int, ...] = ()  # indices of obstacles that do not apply (its own body, say)
    ignore_zones: tuple[int, ...] = ()  # indices of the batch's zones that do not apply


@dataclass
class Plan:
    robot_id: int
    method: str
    path: np.ndarray  # (P, 2), neighbours at most `spacing_m` apart
    length_m: float
    eta_s: float
    cmd_vel: np.ndarray  # (2,)
    escaped: bool = False
    target_blocked: bool = False
    phase: str = "cruise"

    def to_dict(self) -> dict:
        """The reply's plan object (docs/host_ai.md), coordinates rounded to 1e-6 m."""
        return {"path": np.round(self.path, 6).tolist(), **self.summary()}

    def summary(self) -> dict:
        """`to_dict()` without the path (the service writes paths in one vectorised pass)."""
        reply = {
            "id": self.robot_id,
            "method": self.method,
            "length_m": round(self.length_m, 6),
            "eta_s": round(self.eta_s, 6),
            "cmd_vel": np.round(self.cmd_vel, 6).tolist(),
            "phase": self.phase,
        }
        if self.escaped:
            reply["escaped"] = True
        if self.target_blocked:
            reply["target_blocked"] = True
        return reply


@dataclass(frozen=True)
class PlannerSettings:
    spacing_m: float = 0.05
    defense_margin_m: float = ROBOT_RADIUS_M
    use_parabola: bool = True
    use_straight: bool = True
    parabola: ParabolaSettings = field(default_factory=ParabolaSettings)
    errt: ERRTSettings = field(default_factory=ERRTSettings)
    seed: int = 2020


@dataclass
class _Task:
    """One robot's planning state between the stages of a batch."""

    robot: PlanRobot
    shared: Scene  # the scene of every robot with the same defense-area flag and zones
    start: np.ndarray
    target: np.ndarray
    escaped: bool = False
    target_blocked: bool = False
    method: str | None = None
    path: np.ndarray | None = None
    arc_tangent: np.ndarray | None = None
    arc_length_m: float | None = None

    @cached_property
    def scene(self) -> Scene:
        """This robot's own scene: the shared one without the discs it ignores."""
        ignore = self.robot.ignore
        return self.shared.without_discs(ignore) if ignore else self.shared


class HybridPlanner:
    """Plans for many robots per frame (`plan_batch`, or `plan` for one)."""

    def __init__(self, settings: PlannerSettings | None = None) -> None:
        self.settings = settings or PlannerSettings()
        self.rng = np.random.default_rng(self.settings.seed)
        self.cache = WaypointCache(self.settings.errt.cache_size, self.settings.errt.cache_robots)
        # Sample a hair finer than promised so rounding the reply to 1e-6 m keeps the bound.
        self._sample_spacing_m = self.settings.spacing_m - 1e-5

    def scene_for(
        self, field_: Field, obstacles: np.ndarray, allow_defense_area: bool, zones: np.ndarray | None = None
    ) -> Scene:
        """The scene of a robot with this defense-area flag; `zones` are the batch's rectangles
        that apply to it."""
        rects = [np.zeros((0, 4)) if allow_defense_area else field_.defense_areas(self.settings.defense_margin_m)]
        if zones is not None:
            rects.append(np.asarray(zones, dtype=float).reshape(-1, 4))
        obstacles = np.asarray(obstacles, dtype=float).reshape(-1, 3)
        return Scene.build(field_, obstacles[:, :2], obstacles[:, 2], np.vstack(rects), PLANNER_SLACK_M)

    def plan(
        self, field_: Field, obstacles: np.ndarray, robot: PlanRobot, limits: Limits, dt_s: float
    ) -> Plan:
        """One robot's plan; obstacles are rows (x, y, r)."""
        return self.plan_batch(field_, obstacles, [robot], limits, dt_s)[0]

    def plan_batch(
        self,
        field_: Field,
        obstacles: np.ndarray,
        robots: list[PlanRobot],
        limits: Limits,
        dt_s: float,
        expired: Callable[[], bool] | None = None,
        zones: np.ndarray | None = None,
    ) -> list[Plan]:
        """Plans for all robots against the same obstacles (and zones, rows [xmin, ymin, xmax,
        ymax]), in order.

        Rules and the straight line per robot; one parabola search for all robots still
        unplanned (per defense-area flag); ERRT per robot for the rest. `expired` (optional) is
        asked before each of those steps; True raises PlanningTimeout.
        """

        def check() -> None:
            if expired is not None and expired():
                raise PlanningTimeout("the batch ran past its time budget")

        zones = np.zeros((0, 4)) if zones is None else np.asarray(zones, dtype=float).reshape(-1, 4)
        scenes = {
            key: self.scene_for(field_, obstacles, key[0], np.delete(zones, list(key[1]), axis=0))
            for key in {_scene_key(robot) for robot in robots}
        }
        tasks = []
        for robot in robots:
            pos, target = np.asarray(robot.pos, float), np.asarray(robot.target, float)
            tasks.append(_Task(robot, scenes[_scene_key(robot)], pos, target))
            self._prepare(tasks[-1])
        for key, scene in scenes.items():
            waiting = [t for t in tasks if t.method is None and _scene_key(t.robot) == key]
            if waiting and self.settings.use_parabola:
                check()
                self._parabolas(waiting, scene, limits)
        for task in tasks:
            if task.method is None:
                check()
                self._errt(task)
        check()
        return self._plans_of(tasks, limits, dt_s)

    def _prepare(self, task: _Task) -> None:
        """Escape, target rule and the straight line; leaves `method` None if still unplanned.

        Scalar checks against the robot's own scene: a few microseconds each (only discs within
        reach in x are visited), cheaper than any numpy call.
        """
        scene = task.scene
        if not scene.point_free(*task.start):
            task.escaped = True
            task.start = escape_point(scene, task.start)
            if task.start is None:
                task.method = "none"
                return
        if not scene.point_free(*task.target):
            task.target_blocked = True
            task.target = escape_point(scene, task.target)
            if task.target is None:
                task.method = "none"
                return
        start, target = task.start, task.target
        if np.hypot(*(target - start)) < 1e-9 or (
            self.settings.use_straight and scene.segment_free(*start, *target)
        ):
            task.method, task.path = "straight", np.stack([start, target])

    def _parabolas(self, tasks: list[_Task], scene: Scene, limits: Limits) -> None:
        spacing = self._sample_spacing_m
        arcs = best_parabolas(
            np.array([t.start for t in tasks]),
            np.array([t.target for t in tasks]),
            np.array([t.robot.vel for t in tasks], dtype=float),
            limits.v_max_m_s,
            scene,
            self.settings.parabola,
            spacing,
            self._ignored(tasks, scene),
        )
        found = [(task, arc) for task, arc in zip(tasks, arcs, strict=True) if arc is not None]
        if not found:
            return
        chosen = Parabolas.concatenate([arc for _, arc in found])
        tangents, lengths = chosen.tangent_start(), chosen.arc_length().tolist()
        polylines = chosen.polylines(spacing)
        for k, (task, _) in enumerate(found):
            points = polylines[k]
            self.cache.add(task.robot.robot_id, points[:: max(len(points) // 8, 1)])
            task.method, task.path = "parabola", points
            task.arc_tangent, task.arc_length_m = tangents[k], lengths[k]

    @staticmethod
    def _ignored(tasks: list[_Task], scene: Scene) -> np.ndarray | None:
        """(R, K) True where disc k of the shared scene does not apply to task r (None: none)."""
        if not any(task.robot.ignore for task in tasks):
            return None
        ignored = np.zeros((len(tasks), len(scene.radii)), dtype=bool)
        for row, task in enumerate(tasks):
            ignored[row, list(task.robot.ignore)] = True
        return ignored

    def _errt(self, task: _Task) -> None:
        robot_id = task.robot.robot_id
        found = errt_path(
            task.start,
            task.target,
            task.scene,
            self.rng,
            self.settings.errt,
            self.cache.points(robot_id),
        )
        if found is None:
            task.method = "none"
            return
        path, raw = found
        self.cache.add(robot_id, raw[1:-1])
        task.method, task.path = "errt", path

    def _plans_of(self, tasks: list[_Task], limits: Limits, dt_s: float) -> list[Plan]:
        """Every task's plan; the paths of the whole batch are resampled in one pass."""
        moving = [task for task in tasks if task.method != "none"]
        paths = [
            np.vstack([task.robot.pos, task.path]) if task.escaped else task.path for task in moving
        ]
        dense = iter(resample_polylines(paths, self._sample_spacing_m))  # in `moving` order
        plans = []
        for task in tasks:
            if task.method == "none":
                robot = task.robot
                plans.append(self._stay(robot, limits, dt_s, task.escaped, task.target_blocked))
                continue
            # An escape segment in front of an arc: the command follows the polyline instead.
            arc_tangent = None if task.escaped else task.arc_tangent
            arc_length = None if task.escaped else task.arc_length_m
            plan = self._finish(task, next(dense), arc_tangent, arc_length, limits, dt_s)
            plan.target_blocked = task.target_blocked
            plans.append(plan)
        return plans

    def _finish(
        self,
        task: _Task,
        path: np.ndarray,
        arc_tangent: np.ndarray | None,
        arc_length_m: float | None,
        limits: Limits,
        dt_s: float,
    ) -> Plan:
        """Command and eta along the dense path; for an arc, its analytic tangent and length."""
        robot, method, escaped = task.robot, task.method, task.escaped
        vel = np.asarray(robot.vel, dtype=float)
        v_max, a_max = limits.v_max_m_s, limits.a_max_m_s2
        length = polyline_length(path)
        if len(path) < 2 or length == 0.0:
            return self._stay(robot, limits, dt_s, escaped=escaped, method=method)
        chord = path[1] - path[0]
        tangent = arc_tangent if arc_tangent is not None else chord / np.hypot(*chord)
        v_t = float(tangent @ vel)
        straight = method == "straight" and not escaped
        if straight:
            # One segment: the 1-D bang-bang decision (brake once the stopping curve is reached).
            desired = float(stoppable_speed_m_s(length, 0.0, a_max * dt_s, a_max))
            eta = bang_bang_time_s(length, v_t, v_max, a_max)
        else:
            # The same decision against every speed cap ahead (curvature, the stop at the end).
            s, cap, speed = speed_profile(path, v_t, v_max, a_max, arc_length_m)
            desired = float(stoppable_speed_m_s(s[1:], cap[1:], a_max * dt_s, a_max).min())
            eta = profile_time_s(s, speed)
        command = tangent_command(tangent, min(desired, v_max), vel, v_max, a_max, dt_s)
        return Plan(
            robot.robot_id,
            method,
            path,
            length,
            eta,
            command.velocity_m_s,
            escaped,
            False,
            command.phase,
        )

    def _stay(
        self,
        robot: PlanRobot,
        limits: Limits,
        dt_s: float,
        escaped: bool = False,
        target_blocked: bool = False,
        method: str = "none",
    ) -> Plan:
        """No motion planned: hold position and brake as hard as a_max allows."""
        vel = np.asarray(robot.vel, dtype=float)
        speed = float(np.hypot(*vel))
        reach = limits.a_max_m_s2 * dt_s
        brake = vel * max(1.0 - reach / speed, 0.0) if speed > 0 else np.zeros(2)
        pos = np.asarray(robot.pos, dtype=float).reshape(1, 2)
        return Plan(
            robot.robot_id,
            method,
            pos,
            0.0,
            0.0,
            brake,
            escaped,
            target_blocked,
            "decelerate" if speed > 0 else "cruise",
        )


def _scene_key(robot: PlanRobot) -> tuple[bool, tuple[int, ...]]:
    """Robots with the same defense-area flag and ignored zones share one scene."""
    return robot.allow_defense_area, tuple(sorted(set(robot.ignore_zones)))
