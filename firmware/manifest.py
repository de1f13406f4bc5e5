# ruff: noqa: F821 (package() is given by whoever evaluates the manifest)
"""The robot image: every module that goes onto the robot's main board (micropython-lib style).

Evaluated by tools/images.py (`make images` -> build/robot/) with `module`, `package` and
`include` as MicroPython's own tools/manifestfile.py defines them: paths are relative to this
file and every module keeps its package path (firmware/robot.py -> firmware/robot.mpy). The
image's entry point is firmware.robot; all of firmware/ goes on (firmware.hal is the contract the
board's real peripherals are bundled by) and the protocol modules it imports. The tests and the
simulated hardware (sim/hal.py) are not listed.
"""

package(
    "firmware",
    files=[
        "__init__.py",
        "bldc.py",
        "config.py",
        "current_loop.py",
        "dribbler.py",
        "fusion.py",
        "hal.py",
        "kicker.py",
        "kinematics.py",
        "radio_link.py",
        "robot.py",
        "telemetry_log.py",
    ],
    base_path="..",
)
package(
    "protocol",
    files=[
        "__init__.py",
        "addresses.py",
        "compat.py",
        "errors.py",
        "messages.py",
        "portable.py",
        "radio.py",
        "telemetry.py",
    ],
    base_path="..",
)
package("drivers", files=["__init__.py", "nrf24l01.py"], base_path="..")
