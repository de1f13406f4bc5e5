"""The hybrid path planner of MRL's 2020 description: straight line, then the best parabola
through four points, then ERRT; a velocity command along the path; served over a TCP socket.

Modules: `geometry` (field, obstacles, exact checks), `parabola`, `errt`, `trajectory`,
`planner` (the hybrid), `messages` (wire format), `service` (asyncio server), `client`.
"""
