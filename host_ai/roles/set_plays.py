"""Where every robot stands, and who takes the ball, in each game state but running play.

TeamAI asks `SetPlays.step` for a frame's commands whenever the game state (host_ai.game.state)
is not plain running play. The constraints come from the GameState, never from a referee
command: the spots are made legal against its ball distance and zones here (`legal_spot`), and
the hub applies the same zones, distance and speed to the planner, so a robot neither aims at
nor drives through a forbidden place.

- STOP, their free kick, their ball placement: the roles' spots (defenders, goalie, the open
  regions), each pushed out of the ball's circle, the zones and the others' spots; the robot
  that will take our next free kick waits behind the ball at the distance.
- Kickoff (prepare and until the ball moves): a formation in our half outside the centre
  circle; on ours the kicker stands at the ball and, after NORMAL_START, kicks it (a pass or a
  shot, never a dribble: nobody else may touch it before it moved).
- Penalty: the others on a line behind the ball (1 m and the margins); on theirs our keeper on
  its goal line facing the ball; on ours the kicker shoots after NORMAL_START.
- Our free kick: the kicker kicks within the rules' time (a pass or shot; near the deadline, the
  best shot there is); the others take their roles' spots, out of the zones.
- Our ball placement: the placer runs PlaceBall; the others as in STOP.
- Park (timeouts, breaks): a line along our touch line.
Robots beyond `max_robots` (a yellow card) leave by their nearest touch line and wait outside.
"""

from __future__ import annotations

import math

import numpy as np

from host_ai.field import Field
from host_ai.game.state import (
    BALL_PLACEMENT,
    FREE_KICK,
    KICKOFF,
    PARK,
    PENALTY,
    PREPARE_KICKOFF,
    PREPARE_PENALTY,
    GameState,
)
from host_ai.geometry import Vec, angle_of, norm, unit, vec
from host_ai.roles.active import ActiveRole
from host_ai.roles.assignment import ACTIVE, GOALIE, Role, min_cost_assignment
from host_ai.skills.command import RobotCommand
from host_ai.skills.place_ball import PlaceBall
from host_ai.world.state import WorldState

SPOT_KEEP_M = 1.0  # a new spot this close to the one a robot has is not worth a change of course
SPOT_SEPARATION_M = 0.35  # two spots closer than this are moved apart (robot 0.18 m across)
OPPONENT_SEPARATION_M = 0.30  # a spot this close to an opponent's centre is taken (two radii and a gap)
KICK_KINDS = ("shoot", "pass")
DEADLINE_SHOT_S = 1.5  # this close to the free-kick deadline the kicker takes any shot
OFF_FIELD_M = 0.35  # robots sent off wait this far outside the touch line
PARK_STEP_M = 0.5
LINE_BACK_M = 0.4  # the penalty line's spots this far behind the forbidden zone's edge
LINE_SPACING_M = 0.55

# The kickoff formation (ours and theirs), best spots first: in our half, clear of the centre
# circle, two robots wide near the halfway line, the rest covering our goal.
KICKOFF_SPOTS = [
    (-0.9, 1.2), (-0.9, -1.2), (-1.6, 0.0), (-0.5, 2.6), (-0.5, -2.6), (-2.6, 1.2),
    (-2.6, -1.2), (-3.4, 0.0), (-1.8, 3.4), (-1.8, -3.4), (-3.6, 2.6),
]


class SetPlays:
    def __init__(self, active: ActiveRole, place_ball: PlaceBall | None = None) -> None:
        self.active = active
        self.place_ball = place_ball or PlaceBall(active.get_ball)
        self.leaving: set[int] = set()
        """The robots sent off by cards (chosen once; they come back when the count allows)."""
        self._spots: dict[int, Vec] = {}
        self._spots_phase: tuple[str, bool | None, float] | None = None

    # ----- who is on the field -----
    def sent_off(self, world: WorldState, game: GameState) -> set[int]:
        """The robots that must leave: as many as we field beyond max_robots, the ones nearest a
        touch line, never the goalkeeper; kept from frame to frame."""
        self.leaving &= set(world.ours)
        allowed = game.max_robots
        if allowed is None or len(world.ours) <= allowed:
            self.leaving.clear()
            return set()
        excess = len(world.ours) - allowed
        while len(self.leaving) > excess:
            self.leaving.remove(max(self.leaving))
        half_w = world.field.half_width_m
        candidates = sorted((i for i in world.ours if i != game.goalie_id and i not in self.leaving),
                            key=lambda i: (half_w - abs(float(world.ours[i].pos_m[1])), i))
        self.leaving.update(candidates[: excess - len(self.leaving)])
        return set(self.leaving)

    def leave_command(self, world: WorldState, robot_id: int, game: GameState | None = None) -> RobotCommand:
        """Out by the nearest touch line: planned to the line, then straight out, then wait; a
        robot waiting outside steps along the line away from a ball that comes within the
        state's ball distance (a ball rolled over the touch line to one, seed 1)."""
        field = world.field
        pos = world.ours[robot_id].pos_m
        side = 1.0 if pos[1] >= 0.0 else -1.0
        outside = field.half_width_m + OFF_FIELD_M
        if abs(float(pos[1])) < field.half_width_m - 0.1:
            return RobotCommand(target_pos_m=vec(float(pos[0]), side * (field.half_width_m - 0.02)),
                                target_heading_rad=side * math.pi / 2)
        if abs(float(pos[1])) < outside:
            return RobotCommand(vel_m_s=vec(0.0, side * 0.8), omega_rad_s=0.0)
        if game is not None and game.ball_distance_m is not None and world.ball is not None:
            ball = world.ball.pos_m
            if norm(pos - ball) < game.ball_distance_m + field.robot_radius_m + 0.05:
                away = 1.0 if float(pos[0]) >= float(ball[0]) else -1.0
                if abs(float(pos[0])) > field.half_length_m - 0.3 and away * float(pos[0]) > 0.0:
                    away = -away  # the corner: the other way along the line
                return RobotCommand(vel_m_s=vec(away * 0.8, 0.0), omega_rad_s=0.0)
        return RobotCommand(vel_m_s=np.zeros(2), omega_rad_s=0.0)

    # ----- the frame -----
    def step(self, world: WorldState, game: GameState, roles: dict[int, Role]) -> dict[int, RobotCommand]:
        """Commands for the robots in `roles` (the ones on the field) in this game state."""
        if game.phase != BALL_PLACEMENT or not game.ours:
            self.place_ball.reset()
        field = world.field
        ball = world.ball.pos_m if world.ball is not None else np.zeros(2)
        spots: dict[int, Vec] = {}
        commands: dict[int, RobotCommand] = {}
        kicker = game.ball_robot
        if game.phase == PARK:
            spots = self._park(world, list(roles))
        elif game.phase in (PREPARE_KICKOFF, KICKOFF):
            others = [i for i in roles if i != kicker and i != game.goalie_id]
            spots = _assign_spots(world, others, [vec(*s) for s in KICKOFF_SPOTS])
        elif game.phase in (PREPARE_PENALTY, PENALTY):
            spots = self._penalty_line(world, game, [i for i in roles if i not in (kicker, game.goalie_id)], ball)
        else:
            for robot_id, role in roles.items():
                if robot_id == kicker:
                    continue
                spot = role.position_m
                if role.name == ACTIVE:  # the ball is someone else's now: cover our goal from it
                    spot = ball + unit(field.our_goal_m - ball) * 1.0
                spots[robot_id] = spot
            if kicker is None and game.next_ours and game.next_phase == FREE_KICK:
                nearest = min((i for i in spots if roles[i].name != GOALIE),
                              key=lambda i: norm(world.ours[i].pos_m - ball), default=None)
                if nearest is not None:  # the next free kick's kicker waits behind the ball
                    spots[nearest] = ball - unit(field.their_goal_m - ball) * 1.0
        # the goalie: its goal-line spot on their penalty, its role's otherwise
        if game.goalie_id in roles and game.goalie_id != kicker:
            spots[game.goalie_id] = self._goalie_spot(world, game, spots.get(game.goalie_id, roles[game.goalie_id].position_m))
        phase = (game.phase, game.ours, game.since_s)
        if phase != self._spots_phase:
            self._spots, self._spots_phase = {}, phase
        taken: list[Vec] = []
        if kicker in roles:
            taken.append(world.ours[kicker].pos_m)
        for robot_id in sorted(spots, key=lambda i: (i != game.goalie_id, i)):
            spot = spots[robot_id]
            here = world.ours[robot_id].pos_m
            if game.phase == BALL_PLACEMENT and game.ours is False and game.placement_target_m is not None:
                spot = _same_side(spot, here, ball, game.placement_target_m)
            inside_ball = (game.ball_distance_m is not None and world.ball is not None
                           and norm(here - ball) < game.ball_distance_m + field.robot_radius_m)
            if inside_ball or game.zones.contains(here, robot_id):
                # inside the ball's circle or a zone: out the nearest way first (a spot beyond it
                # means a path round or along it, through whoever crowds the ball)
                spot = here
            spot = self.legal_spot(world, game, robot_id, spot, taken)
            kept = self._spots.get(robot_id)
            if kept is not None and norm(spot - kept) < SPOT_KEEP_M:
                # a role's spot wanders from frame to frame; a robot on its way keeps the spot it
                # has while that stays legal (a target that flips makes it circle at speed)
                again = self.legal_spot(world, game, robot_id, kept, taken)
                if norm(again - kept) < 1e-6:
                    spot = kept
            self._spots[robot_id] = spot
            taken.append(spot)
            commands[robot_id] = RobotCommand(target_pos_m=spot, target_heading_rad=_facing(spot, ball))
        if kicker in roles:
            commands[kicker] = self._ball_robot(world, game, kicker)
        return commands

    def _ball_robot(self, world: WorldState, game: GameState, robot_id: int) -> RobotCommand:
        ball = world.ball.pos_m if world.ball is not None else np.zeros(2)
        field = world.field
        if game.phase == BALL_PLACEMENT and game.placement_target_m is not None:
            return self.place_ball.step(world, robot_id, game.placement_target_m)
        if not game.kick_allowed:
            # waiting at the ball for the start: just behind it, facing their goal, not touching
            back = ball - unit(field.their_goal_m - ball) * (field.robot_radius_m + field.ball_radius_m + 0.08)
            return RobotCommand(target_pos_m=back, target_heading_rad=angle_of(field.their_goal_m - ball))
        kinds: tuple[str, ...] = ("shoot",) if game.phase == PENALTY else KICK_KINDS
        late = game.kick_deadline_s is not None and game.kick_deadline_s - world.t_s < DEADLINE_SHOT_S
        return self.active.step(world, robot_id, kinds=kinds, any_shot=late or game.phase in (KICKOFF, PENALTY))

    def _goalie_spot(self, world: WorldState, game: GameState, spot: Vec) -> Vec:
        field = world.field
        if game.phase in (PREPARE_PENALTY, PENALTY) and game.ours is False:
            ball_y = float(world.ball.pos_m[1]) if world.ball is not None else 0.0
            half = field.goal_width_m / 2.0 - field.robot_radius_m
            return vec(-field.half_length_m + 0.03, max(-half, min(half, ball_y * 0.3)))
        return spot

    def _penalty_line(self, world: WorldState, game: GameState, robot_ids: list[int], ball: Vec) -> dict[int, Vec]:
        field = world.field
        rect = game.zones.rects[-1] if game.zones.rects else None
        if rect is None:
            return {}
        # a step behind the zone's edge (the other team lines up behind the ball too), spots
        # LINE_SPACING_M apart: closer than two obstacle clearances leaves a robot no way through
        x = rect[0] - LINE_BACK_M if game.ours else rect[2] + LINE_BACK_M
        ys = _spread(len(robot_ids), field.half_width_m - 0.5, LINE_SPACING_M)
        spots = [vec(x, y) for y in ys]
        return _assign_spots(world, robot_ids, spots)

    def _park(self, world: WorldState, robot_ids: list[int]) -> dict[int, Vec]:
        field = world.field
        y = -(field.half_width_m - 0.25)
        spots = [vec(-field.half_length_m + 0.6 + PARK_STEP_M * k, y) for k in range(len(robot_ids))]
        return _assign_spots(world, sorted(robot_ids), spots)

    def legal_spot(self, world: WorldState, game: GameState, robot_id: int, spot: Vec, taken: list[Vec]) -> Vec:
        """spot moved, if need be, out of the ball's circle, the zones that apply to robot_id, our
        defense area (but for the goalie) and away from the spots already taken."""
        field = world.field
        ball = world.ball.pos_m if world.ball is not None else None
        p = np.asarray(spot, dtype=float).copy()
        # where an opponent stands is no spot (a ring of them round the ball leaves the gaps)
        opponents = [s.pos_m for s in world.theirs.values()]
        here = world.ours[robot_id].pos_m if robot_id in world.ours else None
        first = p = _legalize(field, game, robot_id, p, ball, here)
        around = ball if ball is not None and game.ball_distance_m is not None else None
        for attempt in range(13):
            if attempt:  # step round the ball (or along y) from the first spot, either way in turn
                step = (1 if attempt % 2 else -1) * ((attempt + 1) // 2)
                if around is not None and norm(first - around) > 1e-6:
                    angle = angle_of(first - around) + 0.35 * step
                    p = around + np.array([math.cos(angle), math.sin(angle)]) * norm(first - around)
                else:
                    p = first + vec(0.0, SPOT_SEPARATION_M * step)
                p = _legalize(field, game, robot_id, p, ball, here)
            crowded = [q for q in taken if norm(p - q) < SPOT_SEPARATION_M] + [
                q for q in opponents if norm(p - q) < OPPONENT_SEPARATION_M]
            if not crowded:
                return p
        return first


def _legalize(field: Field, game: GameState, robot_id: int, p: Vec, ball: Vec | None, here: Vec | None) -> Vec:
    """p moved out of what forbids it to robot_id (at `here`, if known): out of a rectangle by
    the side that is nearest counting the robot's way there too, so that a spot that wanders
    inside a zone (the ball rolling along their goal line) does not flip from side to side."""
    r = field.robot_radius_m
    for _ in range(4):
        if ball is not None and game.ball_distance_m is not None:
            keep = game.ball_distance_m + r + 0.05
            if norm(p - ball) < keep:
                away = unit(p - ball) if norm(p - ball) > 1e-6 else unit(field.our_goal_m - ball)
                p = ball + away * keep
        for _ in range(3):  # out of a disc radially, out of a capsule across its line: the deepest first
            distance, normal = min(game.zones.edges(p, robot_id, rects=False), key=lambda e: e[0],
                                   default=(1.0, None))
            if distance >= 0.05:
                break
            p = p + normal * (0.05 - distance)
        for (x0, y0, x1, y1), exempt in zip(game.zones.rects, game.zones.rect_exempt, strict=True):
            if robot_id in exempt or not (x0 < p[0] < x1 and y0 < p[1] < y1):
                continue
            exits = [(p[0] - x0, vec(x0 - 0.05, p[1])), (x1 - p[0], vec(x1 + 0.05, p[1])),
                     (p[1] - y0, vec(p[0], y0 - 0.05)), (y1 - p[1], vec(p[0], y1 + 0.05))]
            exits = [(d + (0.0 if here is None else norm(q - here)), q) for d, q in exits if field.contains(q, r)]
            if exits:
                p = min(exits, key=lambda e: e[0])[1]
        if robot_id != game.goalie_id:
            p = field.push_out_of_defense_area(p, ours=True, margin_m=r + 0.05)
        p = field.clamp(p, 0.02 if robot_id == game.goalie_id else r + 0.02)  # the keeper may stand on its line
        if not game.zones.contains(p, robot_id) and (
            ball is None or game.ball_distance_m is None or norm(p - ball) >= game.ball_distance_m + r):
            break
    return p


def _same_side(spot: Vec, here: Vec, a: Vec, b: Vec) -> Vec:
    """spot, or its mirror image across the line a-b when it lies on the other side of the line
    from `here` and beside the segment: a robot does not cross their placement's path (the ball
    moves along it, and a path round its end met the ball on its way)."""
    along = b - a
    length2 = float(along @ along)
    if length2 < 1e-12:
        return spot

    def side(p: Vec) -> float:
        return float(along[0] * (p[1] - a[1]) - along[1] * (p[0] - a[0]))
    t = float((spot - a) @ along) / length2
    if side(spot) * side(here) >= 0.0 or not 0.0 <= t <= 1.0:
        return spot
    foot = a + t * along
    return 2.0 * foot - spot


def _assign_spots(world: WorldState, robot_ids: list[int], spots: list[Vec]) -> dict[int, Vec]:
    """Each robot to one spot (least total distance); spots beyond the robots stay empty."""
    if not robot_ids or not spots:
        return {}
    cost = np.array([[norm(world.ours[i].pos_m - s) for s in spots] for i in robot_ids])
    return {robot_ids[row]: spots[col] for row, col in min_cost_assignment(cost)}


def _spread(count: int, half_span_m: float, step_m: float) -> list[float]:
    """count y values centred on 0, step_m apart (closer if the span is too small)."""
    if count <= 0:
        return []
    step = min(step_m, 2.0 * half_span_m / max(1, count - 1))
    return [(k - (count - 1) / 2.0) * step for k in range(count)]


def _facing(spot: Vec, ball: Vec) -> float:
    return angle_of(ball - spot) if norm(ball - spot) > 1e-6 else 0.0
