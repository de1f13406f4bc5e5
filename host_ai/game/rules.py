"""The rules' numbers the AI keeps, in SI units: the one place each of them is written.

From the SSL rules (https://robocup-ssl.github.io/ssl-rules/sslrules.html) and the defaults of
the league's game controller (https://github.com/RoboCup-SSL/ssl-game-controller,
`config/ssl-game-controller.yaml`, which judges them). docs/host_ai.md ("Playing by the
referee") has the table with the source of each and the figures measured against it.

Distances to the ball are from the robot's hull (its centre less ROBOT_RADIUS_M), the way the
game controller's automatic referees measure them. It holds numbers only: what they mean for
each game state is host_ai.game.state's job.
"""

from __future__ import annotations

KICK_SPEED_MAX_M_S = 6.5
"""A kick may give the ball at most this speed (BOT_KICKED_BALL_TOO_FAST)."""
STOP_BALL_DISTANCE_M = 0.5
"""In STOP, and for the defending team at a free kick, every robot keeps this far from the ball
(`distance-to-ball-in-stop`)."""
STOP_SPEED_MAX_M_S = 1.5
"""The fastest a robot may move in STOP (BOT_TOO_FAST_IN_STOP)."""
DEFENSE_AREA_DISTANCE_M = 0.2
"""Attackers keep this far from the opponent's defense area in STOP and at free kicks
(ATTACKER_TOO_CLOSE_TO_DEFENSE_AREA)."""
FREE_KICK_TIMEOUT_S = {"A": 5.0, "B": 10.0}
"""The kicking team must kick a free kick within this, by division (`free-kick-timeout`)."""
PREPARE_TIMEOUT_S = 10.0
"""A kickoff or penalty must be ready within this after its PREPARE command (`prepare-timeout`)."""
PLACEMENT_TIME_S = 30.0
"""A ball placement must be done within this (the game controller may add 10 s once)."""
PLACEMENT_TOLERANCE_M = 0.15
"""A placed ball lies within this of the designated position (`ball-placement-tolerance`)."""
PLACEMENT_ROBOT_DISTANCE_M = 0.05
"""After placing, the placing team's robots keep this far from the ball
(`ball-placement-min-robot-distance`)."""
PLACEMENT_NEEDED_M = 1.0
"""Placement is only required when the ball is at least this far from the target."""
PLACEMENT_TARGET_DEFENSE_DISTANCE_M = 0.7
"""A placement target lies at least this far from either defense area."""
BALL_IN_PLAY_M = 0.05
"""After a kickoff, free kick or penalty's start the ball is in play once it moved this far."""
PENALTY_BEHIND_M = 1.0
"""At a penalty kick every robot but the keeper and the kicker is this far behind the ball."""
HALT_STOP_S = 2.0
"""In HALT every robot stops within this (we aim at HALT_STOP_AIM_S)."""
HALT_STOP_AIM_S = 0.5
"""Our own aim for HALT: at rest this soon after the command."""
NO_PROGRESS_S = 5.0
"""No progress with the ball in play for this long ends in a forced restart (division A)."""
YELLOW_CARD_S = 120.0
"""A yellow card takes one robot off (`max_allowed_bots`) for this long."""
CARD_LEAVE_S = 10.0
"""A robot sent off by a card has this long to leave the field."""
