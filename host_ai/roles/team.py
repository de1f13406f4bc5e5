"""One call per frame for the whole team: assign roles, run the Active role, and give every other
robot its positional command (goalie on its goal mouth, the rest on their role's spot), all
facing the ball. That is running play; in every other game state (host_ai.game.state: STOP,
kickoffs, free kicks, penalties, placements, timeouts) host_ai.roles.set_plays gives the
commands, and robots sent off by a card leave the field first. The goalkeeper is the one the
referee names, when it names one of ours.

The positional roles here only stand somewhere; the planner gets them there around obstacles.
A positional spot that lies in the Active robot's way (near the line from it to the ball, the
ball's path over the next moments, where Get Ball meets a rolling ball, or the lane of the
shot or pass it is preparing) is moved sideways
out of that corridor: a teammate standing there makes the planner detour the Active robot at
speed past its meeting point (measured in the end-to-end simulation, docs/host_ai.md).
While a ball rolls into their goal (a shot on its way), nobody goes for it: the Active robot
and every spot step out of its path (end to end, teammates that became Active right after the
kick intercepted our own shots).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from host_ai.game.state import RUNNING, GameState
from host_ai.geometry import Vec, angle_of, closest_point_on_segment, norm, perp, unit
from host_ai.roles.active import ActiveRole
from host_ai.roles.assignment import ACTIVE, GOALIE, AssignmentConfig, Role, assign_roles
from host_ai.roles.set_plays import SetPlays
from host_ai.skills.command import RobotCommand
from host_ai.world.ball_model import BallModel
from host_ai.world.state import WorldState


def goalie_spot(world: WorldState, depth_m: float = 0.25) -> Vec:
    """On the line from our goal centre to the ball, depth_m out, within the posts."""
    field = world.field
    goal = field.our_goal_m
    ball = world.ball.pos_m if world.ball is not None else np.zeros(2)
    spot = goal + unit(ball - goal) * depth_m
    half = field.goal_width_m / 2.0 - field.robot_radius_m
    spot[1] = max(-half, min(half, float(spot[1])))
    spot[0] = max(float(spot[0]), goal[0] + field.robot_radius_m)
    return spot


def shot_crossing(world: WorldState, min_speed_m_s: float = 1.0, model: BallModel | None = None) -> Vec | None:
    """Where a ball rolling into their goal crosses its goal line between the posts, or None."""
    ball, field = world.ball, world.field
    if ball is None or ball.speed_m_s < min_speed_m_s or ball.vel_m_s[0] <= 0.0:
        return None
    model = model or BallModel()
    stop_s = min(4.0, model.stop_time_s(ball.speed_m_s, ball.switch_speed_m_s))
    points, _ = ball.predict(np.linspace(0.0, stop_s, 80), model)
    beyond = np.nonzero(points[:, 0] >= field.half_length_m)[0]
    if len(beyond) == 0:
        return None
    crossing = points[beyond[0]]
    return crossing if abs(float(crossing[1])) <= field.goal_width_m / 2.0 else None


def active_corridor(world: WorldState, active_pos_m: Vec, horizon_s: float = 1.5) -> list[tuple[Vec, Vec]]:
    """The Active robot's way to the ball as segments: robot -> ball -> the ball horizon_s on."""
    if world.ball is None:
        return []
    ball = world.ball
    ahead, _ = ball.predict(horizon_s)
    return [(np.asarray(active_pos_m, dtype=float), ball.pos_m), (ball.pos_m, np.asarray(ahead, dtype=float))]


def clear_of_corridor(spot_m: Vec, corridor: list[tuple[Vec, Vec]], clearance_m: float, world: WorldState) -> Vec:
    """spot_m, or the point clearance_m beside the nearest corridor segment on the spot's side."""
    spot = np.asarray(spot_m, dtype=float)
    for _ in range(2):  # pushed off one segment it may land near the other
        moved = False
        for a, b in corridor:
            nearest = closest_point_on_segment(spot, a, b)
            gap = norm(spot - nearest)
            if gap >= clearance_m:
                continue
            side = spot - nearest if gap > 1e-6 else perp(unit(b - a)) if norm(b - a) > 1e-6 else np.array([0.0, 1.0])
            spot = world.field.clamp(nearest + unit(side) * clearance_m, world.field.robot_radius_m)
            moved = True
        if not moved:
            break
    return spot


class TeamAI:
    def __init__(
        self,
        goalie_id: int | None = None,
        active: ActiveRole | None = None,
        assignment: AssignmentConfig | None = None,
        corridor_clearance_m: float = 0.5,
    ) -> None:
        self.goalie_id = goalie_id
        self.active = active or ActiveRole()
        self.assignment = assignment or AssignmentConfig()
        self.corridor_clearance_m = corridor_clearance_m
        """Positional spots keep this far from the Active robot's corridor (0 turns it off)."""
        self.roles: dict[int, Role] = {}
        self.set_plays = SetPlays(self.active)

    def step(self, world: WorldState, game: GameState | None = None) -> dict[int, RobotCommand]:
        """Every robot of ours in the world -> its command for this frame (roles in `.roles`, for
        the robots on the field); `game` is the game state (None: running play, no referee)."""
        game = game or GameState()
        if game.goalie_id is not None and game.goalie_id in world.ours:
            self.goalie_id = game.goalie_id
        game = replace(game, goalie_id=self.goalie_id)
        leaving = self.set_plays.sent_off(world, game)
        commands = {i: self.set_plays.leave_command(world, i, game) for i in sorted(leaving)}
        if leaving:
            world = replace(world, ours={i: r for i, r in world.ours.items() if i not in leaving})
        self.roles = assign_roles(world, self.goalie_id, self.roles, self.assignment)
        if game.phase == RUNNING:
            commands.update(self._running(world))
        else:
            commands.update(self.set_plays.step(world, game, self.roles))
        return commands

    def _running(self, world: WorldState) -> dict[int, RobotCommand]:
        crossing = shot_crossing(world)
        shot_path = [] if crossing is None else [(world.ball.pos_m, crossing)]
        self._clear_active_corridor(world, shot_path)
        commands = {}
        for robot_id, role in self.roles.items():
            if role.name == ACTIVE and shot_path:
                here = world.ours[robot_id].pos_m
                aside = clear_of_corridor(here, shot_path, self.corridor_clearance_m, world)
                commands[robot_id] = RobotCommand(target_pos_m=aside, target_heading_rad=self._facing_ball(world, aside))
                continue
            if role.name == ACTIVE:
                commands[robot_id] = self.active.step(world, robot_id)
                continue
            spot = goalie_spot(world) if role.name == GOALIE else role.position_m
            commands[robot_id] = RobotCommand(target_pos_m=spot, target_heading_rad=self._facing_ball(world, spot))
        return commands

    def _clear_active_corridor(self, world: WorldState, shot_path: list[tuple[Vec, Vec]]) -> None:
        active = [i for i, role in self.roles.items() if role.name == ACTIVE and i in world.ours]
        if not active or world.ball is None or self.corridor_clearance_m <= 0.0:
            return
        corridor = shot_path or active_corridor(world, world.ours[active[0]].pos_m)
        action = self.active.action
        if not shot_path and action is not None and action.kind in ("shoot", "pass"):
            # the lane the kick will take, short of its end where a pass's receiver stands
            lane = action.target_m - world.ball.pos_m
            reach = max(0.0, norm(lane) - (self.corridor_clearance_m + world.field.robot_radius_m))
            corridor.append((world.ball.pos_m, world.ball.pos_m + unit(lane) * reach))
        for robot_id, role in self.roles.items():
            if role.name in (ACTIVE, GOALIE):
                continue
            spot = clear_of_corridor(role.position_m, corridor, self.corridor_clearance_m, world)
            if norm(spot - role.position_m) > 1e-9:
                self.roles[robot_id] = replace(role, position_m=spot)

    @staticmethod
    def _facing_ball(world: WorldState, spot: Vec) -> float:
        if world.ball is None or norm(world.ball.pos_m - spot) < 1e-6:
            return 0.0 if world.ball is None else math.pi
        return angle_of(world.ball.pos_m - spot)
