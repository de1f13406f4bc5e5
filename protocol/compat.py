# portable: the one shim between MicroPython and CPython
"""`const` and the wrap-around tick arithmetic, the same on MicroPython and CPython.

Portable code (firmware, the wireless board's scheduler, the portable codec) imports these
names from here and nowhere else. It does not provide a clock: time comes in through an
injected object with `ticks_us()`; only the arithmetic on ticks lives here.
"""

try:
    from micropython import const
except ImportError:

    def const(value):
        return value


try:
    from time import ticks_add, ticks_diff
except ImportError:
    # As on MicroPython's microcontroller ports: ticks wrap at 2**30.
    _TICKS_MAX = (1 << 30) - 1
    _TICKS_HALF = 1 << 29

    def ticks_add(ticks, delta):
        return (ticks + delta) & _TICKS_MAX

    def ticks_diff(ticks1, ticks2):
        diff = (ticks1 - ticks2) & _TICKS_MAX
        return diff - _TICKS_MAX - 1 if diff >= _TICKS_HALF else diff


# The period is port-specific (2**30 on microcontrollers, 2**62 on the 64-bit unix port).
TICKS_PERIOD = ticks_add(0, -1) + 1


def wrap_ticks(value):
    """Map an unbounded integer microsecond count (a simulator's time) onto tick values."""
    return value & (TICKS_PERIOD - 1)
