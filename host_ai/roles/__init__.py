"""Roles: role assignment (defenders by threat first, the rest by minimum total cost) and the
Active role with its action layer (shoot / pass / dribble by offense intensity).
"""

from host_ai.roles.active import Action, ActiveConfig, ActiveRole
from host_ai.roles.assignment import AssignmentConfig, Role, assign_roles, min_cost_assignment
from host_ai.roles.team import TeamAI, goalie_spot

__all__ = [
    "Action",
    "ActiveConfig",
    "ActiveRole",
    "AssignmentConfig",
    "Role",
    "TeamAI",
    "assign_roles",
    "goalie_spot",
    "min_cost_assignment",
]
