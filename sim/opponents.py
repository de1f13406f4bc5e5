"""The simulated match's opponents: bodies the field physics moves, playing by the same referee.

They hear the scripted controller's packets through their own RefereeInput and GameTracker (the
rules' state machine of host_ai.game, from their side) and do what a scripted opponent must for
our AI to be tested: stand in a formation, their goalie on its line; take their kickoffs, free
kicks and penalties (the nearest robot goes behind the ball and kicks it at our goal after the
start); keep 0.5 m from the ball when the ball is ours; and on their ball placement the ball
travels to the target at PLACEMENT_SPEED_M_S (a stand-in for their placing robot, which is not
modelled). `adversarial` puts their free robots on a ring just outside the ball's 0.5 m on our
goal's side whenever the ball is ours or stopped: the spots our robots want, so that our
distances are kept by our moves, not by luck.

Positions here are in the vision frame (they attack -x); their game state is in their own
attacking frame, mirrored.
"""

from __future__ import annotations

import math

import numpy as np

from host_ai.field import Field
from host_ai.game.rules import STOP_BALL_DISTANCE_M
from host_ai.game.state import (
    BALL_PLACEMENT,
    FREE_KICK,
    HALT,
    KICKOFF,
    PENALTY,
    PREPARE_KICKOFF,
    PREPARE_PENALTY,
    RUNNING,
    STOP,
    GameState,
    GameTracker,
)
from host_ai.geometry import angle_of, norm, perp, point_segment_distance, unit
from host_ai.skills.command import RobotCommand
from host_ai.ssl.referee import RefereeInput
from host_ai.world.state import BallState, RobotState, WorldState
from sim.world import SimWorld, physics_key

PLACEMENT_SPEED_M_S = 0.8
KICK_M_S = 3.0
RING_GAP_M = 0.06  # adversarial robots' hull this far outside the 0.5 m
RING_ROBOTS = 5
KICKER_GAP_M = 0.04  # their waiting kicker's hull keeps this from the ball on its way behind it


class Opponents:
    def __init__(self, world: SimWorld, color: str, spots: dict[int, np.ndarray], adversarial: bool = False) -> None:
        self.world = world
        self.field: Field = world.field
        self.color = color
        self.key = physics_key(color)
        self.spots = spots
        self.adversarial = adversarial
        self.referee = RefereeInput(color, default_attack_positive_x=False)
        self.game = GameTracker(self.field)
        self.state: GameState | None = None

    def feed(self, packet: bytes, t_s: float) -> None:
        """A referee packet, as the opponents' own receiver would read it."""
        self.referee.feed(packet, t_s)

    def steer(self, dt_s: float) -> None:
        """Their commands for the next physics step (the world's steering, every frame)."""
        physics = self.world.physics
        ball = physics.ball.pos_m.copy()
        self.state = game = self.game.update(self.referee.state, self._their_world())
        ids = sorted(self.spots)
        kicker = game.ball_robot
        ring = self._ring(ball, ids) if self.adversarial and self._ball_is_ours_or_stopped(game) else {}
        keep = STOP_BALL_DISTANCE_M + self.field.robot_radius_m + self.field.ball_radius_m
        for robot_id in ids:
            body = physics.robots[(self.key, robot_id)]
            if game.phase != RUNNING and physics.holds_ball(robot_id, ours=self.key) and not (
                    robot_id == kicker and game.ours):
                physics.ball.held_by = None  # play stopped or the ball is ours: they let it go
            if game.phase == HALT:
                command = RobotCommand(vel_m_s=np.zeros(2), omega_rad_s=0.0)
            elif robot_id == kicker and game.ours:
                command = self._kicker(body.pos_m, body.heading_rad, ball, go=game.kick_allowed
                                       and game.phase in (KICKOFF, FREE_KICK, PENALTY))
            elif game.phase not in (RUNNING, HALT) and norm(body.pos_m - ball) < keep and robot_id != kicker:
                # inside the ball's circle when play stops: out radially first, never through the ball
                out = ball + unit(body.pos_m - ball if norm(body.pos_m - ball) > 1e-6 else np.array([1.0, 0.0])) * (keep + 0.05)
                command = RobotCommand(target_pos_m=out, target_heading_rad=angle_of(ball - out))
            elif robot_id in ring:
                command = RobotCommand(target_pos_m=ring[robot_id], target_heading_rad=angle_of(ball - ring[robot_id]))
            else:
                command = RobotCommand(target_pos_m=self._spot(robot_id, ball, game), target_heading_rad=math.pi)
            if game.phase != RUNNING and command.target_pos_m is not None and robot_id != kicker:
                # their go-to-point knows no obstacles: round the ball, never through it
                detour = _around(body.pos_m, command.target_pos_m, ball, keep + 0.05)
                command = RobotCommand(target_pos_m=detour, target_heading_rad=command.target_heading_rad)
            physics.command(robot_id, command, ours=self.key)
        if game.phase == BALL_PLACEMENT and game.ours and game.placement_target_m is not None:
            self._carry_ball(-np.asarray(game.placement_target_m, dtype=float), dt_s)

    @staticmethod
    def _ball_is_ours_or_stopped(game: GameState) -> bool:
        """STOP or our free kick (their view: not theirs): where our robots take up spots near
        the ball (kickoffs, penalties and placements have their own rules for them)."""
        return game.phase == STOP or (game.phase == FREE_KICK and game.ours is False)

    def _spot(self, robot_id: int, ball: np.ndarray, game: GameState) -> np.ndarray:
        spot = self.spots[robot_id].copy()
        if robot_id == 0:  # their goalie follows the ball along its goal line
            half_goal = self.field.goal_width_m / 2.0 - self.field.robot_radius_m
            spot[1] = max(-half_goal, min(half_goal, float(ball[1]) * 0.5))
            return spot
        if game.phase in (PREPARE_KICKOFF, KICKOFF):
            spot[0] = max(float(spot[0]), self.field.centre_circle_radius_m + 0.3)
        if game.phase in (PREPARE_PENALTY, PENALTY):
            spot[0] = float(ball[0]) + 1.3 if game.ours else max(float(spot[0]), float(ball[0]) - 1.3)
        keep = STOP_BALL_DISTANCE_M + self.field.robot_radius_m + 0.1
        if game.phase != RUNNING and norm(spot - ball) < keep:
            spot = ball + unit(spot - ball if norm(spot - ball) > 1e-6 else np.array([1.0, 0.0])) * keep
        return spot

    def _ring(self, ball: np.ndarray, ids: list[int]) -> dict[int, np.ndarray]:
        """Their free robots nearest the ball on the ring our robots want: on our goal's side."""
        field = self.field
        free = sorted((i for i in ids if i != 0), key=lambda i: norm(self.world.physics.robots[(self.key, i)].pos_m - ball))
        toward = angle_of(field.our_goal_m - ball)
        radius = STOP_BALL_DISTANCE_M + RING_GAP_M + field.robot_radius_m + field.ball_radius_m
        out = {}
        for k, robot_id in enumerate(free[:RING_ROBOTS]):
            angle = toward + math.radians(-70.0 + 35.0 * k)
            spot = ball + radius * np.array([math.cos(angle), math.sin(angle)])
            out[robot_id] = field.clamp(spot, field.robot_radius_m)
        return out

    def _kicker(self, pos: np.ndarray, heading: float, ball: np.ndarray, go: bool) -> RobotCommand:
        """Behind the ball facing our goal; after the start, into the ball and kick."""
        aim = angle_of(self.field.our_goal_m - ball)
        direction = np.array([math.cos(aim), math.sin(aim)])
        behind = ball - direction * 0.2
        if not go:  # to its back round the ball, not through it (it would carry the ball off its mark)
            clearance = self.field.robot_radius_m + self.field.ball_radius_m + KICKER_GAP_M
            return RobotCommand(target_pos_m=self.field.clamp(_around(pos, behind, ball, clearance), 0.0),
                                target_heading_rad=aim)
        lined_up = norm(pos - behind) < 0.06 and abs(math.remainder(heading - aim, 2 * math.pi)) < 0.1
        if lined_up or norm(pos - ball) < 0.15:
            return RobotCommand(vel_m_s=direction * 0.8, target_heading_rad=aim, dribbler=True, kick_m_s=KICK_M_S)
        return RobotCommand(target_pos_m=self.field.clamp(behind, 0.0), target_heading_rad=aim)

    def _carry_ball(self, target: np.ndarray, dt_s: float) -> None:
        physics = self.world.physics
        ball = physics.ball.pos_m
        to_go = target - ball
        if norm(to_go) < 0.01:
            physics.set_ball(target, np.zeros(2))
            return
        step = min(norm(to_go), PLACEMENT_SPEED_M_S * dt_s)
        physics.set_ball(ball + unit(to_go) * step, np.zeros(2))

    def _their_world(self) -> WorldState:
        """The field as their AI would see it: their attacking frame (ours mirrored)."""
        physics = self.world.physics
        bodies = {}
        for (key, robot_id), body in physics.robots.items():
            if key == self.key:
                bodies[robot_id] = RobotState(robot_id, -body.pos_m, body.heading_rad + math.pi, -body.vel_m_s)
        ball = BallState(-physics.ball.pos_m, -physics.ball.vel_m_s)
        return WorldState(physics.t_s, ball, bodies, {}, self.field)


def _around(pos: np.ndarray, target: np.ndarray, ball: np.ndarray, clearance_m: float) -> np.ndarray:
    """target, or a waypoint beside the ball on pos's side when the straight way passes the ball
    closer than clearance_m (from inside that distance, the target: the way out is straight)."""
    if norm(target - pos) < 1e-6 or norm(pos - ball) < clearance_m:
        return target  # nothing to go round, or already inside: straight out is the way
    if point_segment_distance(ball, pos, target) >= clearance_m:
        return target
    direction = unit(target - pos)
    side = perp(direction)
    if float((pos - ball) @ side) < 0.0:
        side = -side
    return ball + side * (clearance_m + 0.15)
