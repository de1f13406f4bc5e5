"""The team's AI on the PC: world model, skills and roles, and the hybrid path planner
(parabola first, ERRT as fallback) served over a socket.
"""
