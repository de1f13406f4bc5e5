"""A portable model of the robot's main-board firmware (drivers, control, radio, failsafe) over a HAL,
with simulated hardware and a physical plant so it is tested without flashing anything.
"""
