"""The Active role with its action layer (MRL 2020, 2.2.1): each frame pick the action (shoot,
pass to an attacker, dribble to a spot) that maximises the offense intensity score, then run
Get Ball towards the angle that action needs; once the ball is held facing the action's target,
kick (shot, pass) or carry it there (dribble).

Picking opponents' robots and chip kicks are not among the actions; the receiver's own
behaviour is the attacker role's business.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from host_ai.game.rules import KICK_SPEED_MAX_M_S
from host_ai.geometry import Vec, angle_of, from_angle, norm, unit, wrap_angle
from host_ai.roles.evaluation import (
    OffenseConfig,
    lanes_free,
    offense_intensities,
    offense_view,
    open_shot,
)
from host_ai.skills.command import RobotCommand
from host_ai.skills.get_ball import GetBall
from host_ai.world.ball_model import BallModel
from host_ai.world.state import WorldState


@dataclass(frozen=True)
class Action:
    kind: str
    """'shoot', 'pass' or 'dribble'."""
    target_m: Vec
    score: float
    kick_m_s: float = 0.0
    receiver_id: int | None = None
    aim_tolerance_rad: float = math.radians(4.0)
    """How far off the target the robot may face when it kicks."""


@dataclass(frozen=True)
class ActiveConfig:
    offense: OffenseConfig = field(default_factory=OffenseConfig)
    ball_model: BallModel = field(default_factory=BallModel)
    shoot_speed_m_s: float = 6.0
    min_shot_angle_rad: float = math.radians(2.0)
    shot_range_m: float = 6.0
    """Beyond this distance from the goal a shot's score fades linearly to nothing at twice it."""
    shot_bonus: float = 1.0
    pass_arrival_m_s: float = 2.0
    pass_min_m: float = 1.0
    pass_discount: float = 0.8
    dribble_step_m: float = 1.0
    dribble_directions: int = 8
    dribble_discount: float = 0.6
    dribble_speed_m_s: float = 1.0
    dribble_reached_m: float = 0.25
    """A dribble is done (and the action chosen afresh) once the ball is this near its spot."""
    switch_margin: float = 0.15
    """A new action must beat the current one by this fraction to replace it."""
    teammate_lookahead_s: float = 0.4
    """Teammates block a lane where they are and where their velocity takes them this soon."""
    holding_switch_margin: float = 1.0
    """...and by this one while the robot holds the ball for a kick (it is turning to the target;
    in the end-to-end simulation a shot that flickered to a pass there cost the goal)."""
    kick_facing_tolerance_rad: float = math.radians(4.0)
    kick_turn_rate_max_rad_s: float = 0.6
    """No kick while the robot still turns faster than this: the ball leaves along the heading
    of the moment the kicker fires, which a turning robot has already left."""
    shot_aim_fraction: float = 0.3
    """A shot may leave at most this fraction of the open angle off its middle."""
    pass_aim_m: float = 0.1
    """A pass may arrive at most this far beside the receiver."""


class ActiveRole:
    def __init__(self, config: ActiveConfig | None = None, get_ball: GetBall | None = None) -> None:
        self.config = config or ActiveConfig()
        self.get_ball = get_ball or GetBall()
        self.action: Action | None = None

    def candidate_actions(self, world: WorldState, robot_id: int, kinds: tuple[str, ...] | None = None,
                          any_shot: bool = False) -> list[Action]:
        """Every action the layer weighs (of `kinds`, all when None), each scored from where the
        ball is now; `any_shot` keeps a shot however narrow its opening (a set piece that must
        be kicked)."""
        c = self.config
        if world.ball is None:
            return []
        ball = world.ball.pos_m
        field = world.field

        def kinds_ok(kind: str) -> bool:
            return kinds is None or kind in kinds

        opponents = [r.pos_m for r in world.theirs.values()]
        attackers = [i for i in world.ours if i != robot_id]
        # Our own robots stop a kicked ball as well as theirs do (seen end to end: attackers
        # crossing the lane took the shot), where they are and where they are heading.
        mates = [world.ours[i].pos_m for i in attackers]
        mates += [world.ours[i].pos_m + world.ours[i].vel_m_s * c.teammate_lookahead_s for i in attackers]
        blockers = opponents + mates
        view = offense_view(world, c.offense)
        actions = []
        shot = open_shot(ball, blockers, field)
        if kinds_ok("shoot") and (any_shot or shot.open_angle_rad >= c.min_shot_angle_rad):
            distance = norm(field.their_goal_m - ball)
            reach = max(0.0, min(1.0, 2.0 - distance / c.shot_range_m))
            score = (shot.open_angle_rad / c.offense.angle_scale_rad + c.shot_bonus) * reach
            tolerance = min(c.kick_facing_tolerance_rad, c.shot_aim_fraction * shot.open_angle_rad)
            if any_shot:  # a narrow (or closed) mouth: aim at its middle as well as a kick can
                tolerance = max(tolerance, c.min_shot_angle_rad / 2.0)
            actions.append(Action("shoot", shot.target_m, score, c.shoot_speed_m_s, None, tolerance))
        receivers = []
        if kinds_ok("pass") and attackers:
            # every lane at once; a receiver is no blocker of its own lane (now or where it heads)
            owners = np.array([-1] * len(opponents) + attackers + attackers)
            ends = np.array([world.ours[i].pos_m for i in attackers], dtype=float)
            free = lanes_free(ball, ends, np.array(blockers, dtype=float).reshape(-1, 2), field,
                              ignored=owners[None, :] == np.array(attackers)[:, None])
            for receiver_id, receiver, lane_free in zip(attackers, ends, free, strict=True):
                distance = norm(receiver - ball)
                if distance >= c.pass_min_m and lane_free:
                    receivers.append((receiver_id, world.ours[receiver_id].pos_m, distance))
        spots = []
        for k in range(c.dribble_directions if kinds_ok("dribble") else 0):
            spot = ball + from_angle(2.0 * math.pi * k / c.dribble_directions, c.dribble_step_m)
            if not field.contains(spot, field.robot_radius_m) or field.in_defense_area(spot, ours=False):
                continue
            if field.in_defense_area(spot, ours=True):
                continue
            spots.append(spot)
        # every intensity of the frame in one pass: after a pass the passer is an attacker too
        intensities = offense_intensities(
            world, [r for _, r, _ in receivers] + spots,
            [[i for i in world.ours if i != receiver_id] for receiver_id, _, _ in receivers] + [attackers] * len(spots),
            view, c.offense)
        for (receiver_id, receiver, distance), intensity in zip(receivers, intensities[:len(receivers)], strict=True):
            kick = min(KICK_SPEED_MAX_M_S, c.ball_model.kick_speed_m_s(distance, c.pass_arrival_m_s))
            tolerance = min(c.kick_facing_tolerance_rad, math.atan2(c.pass_aim_m, distance))
            actions.append(Action("pass", receiver.copy(), c.pass_discount * intensity, kick, receiver_id, tolerance))
        for spot, intensity in zip(spots, intensities[len(receivers):], strict=True):
            actions.append(Action("dribble", spot, c.dribble_discount * intensity))
        return actions

    def choose_action(self, world: WorldState, robot_id: int, kinds: tuple[str, ...] | None = None,
                      any_shot: bool = False) -> Action | None:
        """The best candidate, keeping the current action unless a new one is clearly better
        (by far more while the robot holds the ball to kick it)."""
        actions = self.candidate_actions(world, robot_id, kinds, any_shot)
        if not actions:
            self.action = None
            return None
        best = max(actions, key=lambda a: a.score)
        current = self._refreshed_current(actions, world.ball.pos_m if world.ball is not None else None)
        aiming = self.get_ball.last_mode.get(robot_id) == "hold" and current is not None and current.kind != "dribble"
        margin = self.config.holding_switch_margin if aiming else self.config.switch_margin
        if current is not None and best.score <= current.score * (1.0 + margin):
            best = current
        self.action = best
        return best

    def _refreshed_current(self, actions: list[Action], ball_m: Vec | None = None) -> Action | None:
        """This frame's version of the current action, or None once it is done or gone. A
        dribble keeps its spot until the ball gets there (its candidates move with the ball, and
        a dribble refreshed to the nearest one went on for good, end to end, seed 7); then the
        choice is free again."""
        if self.action is None:
            return None
        same = [a for a in actions if a.kind == self.action.kind and a.receiver_id == self.action.receiver_id]
        if not same:
            return None
        nearest = min(same, key=lambda a: norm(a.target_m - self.action.target_m))
        if self.action.kind != "dribble":
            return nearest
        if ball_m is not None and norm(ball_m - self.action.target_m) <= self.config.dribble_reached_m:
            return None
        return Action("dribble", self.action.target_m, nearest.score)

    def step(self, world: WorldState, robot_id: int, kinds: tuple[str, ...] | None = None,
             any_shot: bool = False) -> RobotCommand:
        """This frame's command for the Active robot robot_id (choosing among `kinds` of action,
        all when None; see `candidate_actions` for `any_shot`)."""
        action = self.choose_action(world, robot_id, kinds, any_shot)
        if action is None:
            return RobotCommand(vel_m_s=np.zeros(2))
        command = self.get_ball.step(world, robot_id, action.target_m)
        if self.get_ball.last_mode.get(robot_id) != "hold":
            return command
        robot = world.robot(robot_id)
        facing_error = abs(wrap_angle(angle_of(action.target_m - robot.pos_m) - robot.heading_rad))
        if facing_error > action.aim_tolerance_rad:
            return command
        if action.kind != "dribble" and abs(robot.omega_rad_s) > self.config.kick_turn_rate_max_rad_s:
            return RobotCommand(vel_m_s=np.zeros(2), target_heading_rad=angle_of(action.target_m - robot.pos_m),
                                dribbler=True)
        if action.kind == "dribble":
            heading = angle_of(action.target_m - robot.pos_m)
            speed = min(self.config.dribble_speed_m_s, 2.0 * norm(action.target_m - robot.pos_m))
            return RobotCommand(
                vel_m_s=unit(action.target_m - robot.pos_m) * speed, target_heading_rad=heading, dribbler=True
            )
        return RobotCommand(vel_m_s=np.zeros(2), target_heading_rad=robot.heading_rad, kick_m_s=action.kick_m_s)
