"""The robot's main-board firmware (drivers, control, radio, failsafe) over a HAL: the robot image,
portable to MicroPython; its modules are listed in firmware/manifest.py. The simulated hardware
and the physical plant it is tested on without flashing are sim's (sim.hal, sim.plant, sim.robot).
"""
