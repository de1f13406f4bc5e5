"""Blocking drivers in simulated time: a driver written for a real board (it sleeps, polls
STATUS, reads a clock) runs unmodified against a node's simulated nRF24L01+.

CPython only. Each program (a function that builds the driver and uses it) runs in its own
thread, bound to one node, but never beside the simulator: exactly one of {the simulator, the
program threads} runs at any moment, handed over with one pair of locks per program. A
program runs inside a simulator event (its wake-up), at that event's time, and its node's MCU
cursor advances as its SPI and pin traffic costs time (sim_radio.bus). It gives the simulator
back whenever it must wait for simulated time:

- `time.sleep(s)` (and `utime.sleep`/`sleep_ms`/`sleep_us`) schedules the program's wake-up at
  the node's time + s and blocks until the simulator gets there;
- every SPI or pin action at instant t (the node's `_sync` hook, see sim_radio.bus) first lets
  the simulator process every event at or before t, so a driver polling STATUS sees the chip
  change state exactly when it would;
- every clock read (`time.monotonic_ns`, `utime.ticks_us`, ...) costs `clock_read_us` of MCU
  time (so a loop that spins on the clock advances) and then syncs the same way.

When nothing is due before t (and t is within the current `run_until`) the program carries on
without a hand-over, so a thread switch happens only when an event lies in its way; the
simulator's clock then moves to the whole microsecond at or below the node's MCU cursor (the
cursor keeps its fraction, as in a callback), so `sim.now_us` and the chip follow the program.

What is patched, exactly: for each module given to `Hosts(modules=...)`, the module's global
names bound to the `time` module (usually `time`) and those bound to one of `time.sleep`,
`monotonic`, `monotonic_ns`, `perf_counter`, `perf_counter_ns`, `time`, `time_ns` (a
`from time import sleep`) are rebound to `CLOCK` (or its method of that name); `close()` puts
the originals back. Nothing else: not `sys.modules`, not other modules, not a driver's private
copy of a function taken before. `CLOCK` is also a `utime` module: a MicroPython-style driver
that does `import utime` imports under CPython when `sys.modules["utime"]` is `CLOCK`. `CLOCK`
dispatches per thread: in a program's thread it reads and sleeps on that program's node, in
any other thread it is the real `time` (and the `utime` names run on the real clock), so
several instances of one driver module on several nodes share the module.

Errors: an exception in a program surfaces in the main thread, from the `sim.run_until` (or
`Program.join`) during which it happened, and again from `join`. A program that keeps the
simulator waiting longer than `wall_timeout_s` of wall time (a loop that never sleeps, reads a
clock or touches the radio) raises HostTimeout there. `close()` (or leaving the `with`) stops
every program at its next wait (it raises `HostStopped`, a BaseException, inside it) and joins
every thread, each within `wall_timeout_s`.

Not here: an interrupt-driven third-party driver (IRQ handlers run as simulator callbacks, not
in a program's thread), a program driving another node's pins than its own, true parallelism.
"""

from __future__ import annotations

import threading
import time as _time
from collections.abc import Callable, Iterable
from math import ceil
from types import ModuleType
from typing import Any

from protocol.compat import ticks_add, ticks_diff, wrap_ticks
from sim_radio.engine import Node, Simulator

CLOCK_READ_US = 1.0  # MCU time one clock read costs a program (a spinning loop moves on)
WALL_TIMEOUT_S = 30.0
JOIN_STEP_US = 1000  # Program.join's run_until steps: a program hands over once per step

_local = threading.local()  # .program: the Program this thread runs, if any
_real_ticks_origin_ns = _time.monotonic_ns()


class HostTimeout(RuntimeError):
    """A program held the simulator (or would not stop) for longer than the wall timeout."""


class HostStopped(BaseException):  # noqa: N818 (a signal like SystemExit, not an error)
    """Raised inside a program's thread when its Hosts closes; unwinds the driver's code."""


def _current() -> Program | None:
    return getattr(_local, "program", None)


class _Clock:
    """`time` and `utime` at once, per thread (see the module docstring)."""

    # time
    def sleep(self, seconds: float) -> None:
        program = _current()
        if program is None:
            _time.sleep(seconds)
        else:
            program._sleep_us(seconds * 1e6)

    def monotonic(self) -> float:
        program = _current()
        return _time.monotonic() if program is None else program._read_us() / 1e6

    def monotonic_ns(self) -> int:
        program = _current()
        return _time.monotonic_ns() if program is None else round(program._read_us() * 1000)

    perf_counter = monotonic
    perf_counter_ns = monotonic_ns

    def time(self) -> float:
        program = _current()
        return _time.time() if program is None else program._read_us() / 1e6

    def time_ns(self) -> int:
        program = _current()
        return _time.time_ns() if program is None else round(program._read_us() * 1000)

    # utime
    def sleep_ms(self, ms: int) -> None:
        program = _current()
        if program is None:
            _time.sleep(ms / 1e3)
        else:
            program._sleep_us(ms * 1000)

    def sleep_us(self, us: int) -> None:
        program = _current()
        if program is None:
            _time.sleep(us / 1e6)
        else:
            program._sleep_us(us)

    def ticks_us(self) -> int:
        program = _current()
        if program is None:
            return wrap_ticks((_time.monotonic_ns() - _real_ticks_origin_ns) // 1000)
        return wrap_ticks(ceil(program._read_us()))

    ticks_cpu = ticks_us

    def ticks_ms(self) -> int:
        program = _current()
        if program is None:
            return wrap_ticks((_time.monotonic_ns() - _real_ticks_origin_ns) // 1_000_000)
        return wrap_ticks(int(program._read_us()) // 1000)

    @staticmethod
    def ticks_diff(ticks1: int, ticks2: int) -> int:
        return ticks_diff(ticks1, ticks2)

    @staticmethod
    def ticks_add(ticks: int, delta: int) -> int:
        return ticks_add(ticks, delta)

    def __getattr__(self, name: str) -> Any:
        return getattr(_time, name)  # strftime, struct_time, ...: the real module's

    def __repr__(self) -> str:
        return "<sim_radio.host.CLOCK: time/utime on the calling program's node>"


CLOCK = _Clock()
_TIME_FUNCTIONS = ("sleep", "monotonic", "monotonic_ns", "perf_counter", "perf_counter_ns",
                   "time", "time_ns")


def _replacement(value: Any) -> Any:
    """What a module global bound to `value` is rebound to (None: it stays)."""
    if value is _time:
        return CLOCK
    for name in _TIME_FUNCTIONS:
        if value is getattr(_time, name):
            return getattr(CLOCK, name)
    return None


class _Patches:
    """Module globals rebound to CLOCK, counted per user so nested Hosts restore only once."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._users: dict[str, int] = {}
        self._saved: dict[str, list[tuple[str, Any]]] = {}

    def apply(self, module: ModuleType) -> None:
        key = module.__name__
        with self._lock:
            self._users[key] = self._users.get(key, 0) + 1
            if self._users[key] > 1:
                return
            saved = []
            for name, value in list(vars(module).items()):
                replacement = _replacement(value)
                if replacement is not None:
                    saved.append((name, value))
                    setattr(module, name, replacement)
            self._saved[key] = saved

    def restore(self, module: ModuleType) -> None:
        key = module.__name__
        with self._lock:
            self._users[key] -= 1
            if self._users[key]:
                return
            del self._users[key]
            for name, value in self._saved.pop(key):
                setattr(module, name, value)

    def names(self, module: ModuleType) -> list[str]:
        with self._lock:
            return [name for name, _ in self._saved.get(module.__name__, [])]


_PATCHES = _Patches()


class Program:
    """One blocking program on one node; made by `Hosts.start`."""

    def __init__(
        self,
        hosts: Hosts,
        node: Node,
        target: Callable[..., Any],
        args: tuple[Any, ...],
        kwargs: dict[str, Any],
        name: str,
    ) -> None:
        self._hosts = hosts
        self._sim = hosts._sim
        self.node = node
        self.name = name
        self.result: Any = None
        self.exception: BaseException | None = None
        self.done = False
        self.finished_us: int | None = None  # simulated time at which target returned
        self.handovers = 0  # times it gave the simulator back (a cost figure)
        self._target = target
        self._args = args
        self._kwargs = kwargs
        # two locks used as binary semaphores (held = "wait here"; a plain lock is released by
        # the other thread, much cheaper than threading.Semaphore's Python-level Condition)
        self._go = threading.Lock()  # simulator -> program
        self._back = threading.Lock()  # program -> simulator
        self._go.acquire()
        self._back.acquire()
        self._stop = False
        self._thread = threading.Thread(target=self._main, name=f"sim-host-{name}", daemon=True)

    # ----- the program's thread -----

    def _main(self) -> None:
        _local.program = self
        self._go.acquire()
        try:
            if not self._stop:
                self.result = self._target(*self._args, **self._kwargs)
        except HostStopped:
            pass
        except BaseException as exc:  # noqa: BLE001 (it surfaces in the main thread)
            self.exception = exc
        finally:
            self.finished_us = ceil(max(self.node.cursor_us, self._sim._now))
            self.done = True
            self._back.release()

    def _wait_until(self, t_us: int) -> None:
        """Let the simulator process everything at or before `t_us`, then go on at `t_us`."""
        if self._stop:
            raise HostStopped
        sim = self._sim
        heap = sim._heap
        if t_us <= sim._until_us and (not heap or heap[0][0] > t_us):
            # nothing is due before t_us: the simulator is there already. Its clock follows to
            # the whole us below the node's cursor (the chip reads it, e.g. for RPD), which
            # keeps the cursor's fraction for the next cost.
            now = int(self.node.cursor_us)
            if now > sim._now:
                sim._now = now
            return
        sim._push(t_us, self._hosts._resume, self)
        self.handovers += 1
        self._back.release()
        self._go.acquire()
        if self._stop:
            raise HostStopped

    def _sleep_us(self, us: float) -> None:
        if us < 0:
            raise ValueError("sleep length must be non-negative")
        self._wait_until(ceil(self.node.spend(us)))

    def _read_us(self) -> float:
        node = self.node
        t = node.spend(self._hosts.clock_read_us)
        self._wait_until(ceil(t))
        return t

    # ----- the main thread -----

    def join(self, timeout_us: int | None = None, step_us: int = JOIN_STEP_US) -> Any:
        """Run the simulator until the program has ended (at most `timeout_us` more simulated
        us), in `run_until` steps of `step_us`: the simulator stops at the end of the step in
        which the program returned (`finished_us` says when). Its return value, or its
        exception raised here; TimeoutError if it is still running at the deadline."""
        if step_us <= 0:
            raise ValueError("step_us must be positive")
        sim = self._sim
        deadline = None if timeout_us is None else sim._now + timeout_us
        while not self.done:
            if self._hosts._closed:
                raise RuntimeError(f"program {self.name} was stopped: its Hosts is closed")
            if not sim._heap:
                raise RuntimeError(f"program {self.name} is waiting for nothing (no event queued)")
            if deadline is not None and sim._now >= deadline:
                raise TimeoutError(f"program {self.name} still running after {timeout_us} us")
            end = sim._now + step_us
            sim.run_until(end if deadline is None else min(end, deadline))
        if self.exception is not None:
            raise self.exception
        return self.result

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def __repr__(self) -> str:
        state = "done" if self.done else "running"
        return f"<Program {self.name} on {self.node.name} {state}>"


class Hosts:
    """The blocking programs of one simulation. `start(node, target, *args)` runs
    `target(*args)` in its own thread on `node`'s clock from the next simulator run; `modules`
    are the driver modules whose `time` is replaced while this object is open (see the module
    docstring for exactly what). A context manager: leaving it stops every program."""

    def __init__(
        self,
        sim: Simulator,
        modules: Iterable[ModuleType | str] = (),
        clock_read_us: float = CLOCK_READ_US,
        wall_timeout_s: float = WALL_TIMEOUT_S,
    ) -> None:
        if clock_read_us <= 0:
            raise ValueError("clock_read_us must be positive (a spinning loop must move on)")
        if wall_timeout_s <= 0:
            raise ValueError("wall_timeout_s must be positive")
        self._sim = sim
        self.clock_read_us = clock_read_us
        self.wall_timeout_s = wall_timeout_s
        self._programs: list[Program] = []
        self._closed = False
        self._modules: list[ModuleType] | None = []
        for module in modules:
            if isinstance(module, str):
                module = __import__(module, fromlist=["_"])
            if not isinstance(module, ModuleType):
                raise TypeError(f"modules must be modules or their names, got {module!r}")
            _PATCHES.apply(module)
            self._modules.append(module)

    @staticmethod
    def patched_names(module: ModuleType) -> list[str]:
        """The global names of `module` currently rebound to CLOCK."""
        return _PATCHES.names(module)

    def start(
        self, node: Node, target: Callable[..., Any], *args: Any, name: str | None = None,
        **kwargs: Any,
    ) -> Program:
        """Run `target(*args, **kwargs)` as `node`'s MCU, from the simulator's current time."""
        if self._closed:
            raise RuntimeError("Hosts is closed")
        if _current() is not None:
            raise RuntimeError("start programs from the main thread, not from a program")
        if node._sim is not self._sim:
            raise ValueError(f"node {node.name!r} belongs to another simulator")
        if not callable(target):
            raise TypeError(f"target must be callable, got {target!r}")
        for program in self._programs:
            if program.node is node and not program.done:
                raise ValueError(f"node {node.name!r} already runs program {program.name!r}")
        program = Program(self, node, target, args, kwargs, name or node.name)
        self._programs.append(program)
        node._sync = program._wait_until  # the bus calls it before each action
        program._thread.start()
        self._sim._push(self._sim._now, self._resume, program)
        return program

    @property
    def programs(self) -> list[Program]:
        return list(self._programs)

    def _resume(self, program: Program) -> None:
        """Simulator event: run `program` until it waits again (or ends)."""
        if program.done or self._closed:
            return
        program._go.release()
        if not program._back.acquire(timeout=self.wall_timeout_s):
            self._closed = True  # it still runs: nothing may run beside it any more
            program._stop = True  # its next wait ends it
            raise HostTimeout(
                f"program {program.name} ran {self.wall_timeout_s:g} s of wall time without "
                "waiting on the simulator (no sleep, clock read or radio access)"
            )
        if program.done:
            if program.node._sync == program._wait_until:
                program.node._sync = None
            if program.exception is not None:
                raise program.exception

    def close(self) -> None:
        """Stop every program at its wait and join its thread; restore the patched modules."""
        if _current() is not None:
            raise RuntimeError("close Hosts from the main thread, not from a program")
        if self._modules is None:
            return
        self._closed = True
        stuck = []
        for program in self._programs:
            if program.node._sync == program._wait_until:
                program.node._sync = None
            if not program._thread.is_alive():
                continue
            program._stop = True
            program._go.release()
            program._thread.join(self.wall_timeout_s)
            if program._thread.is_alive():
                stuck.append(program.name)
        for module in self._modules:
            _PATCHES.restore(module)
        self._modules = None
        if stuck:
            raise HostTimeout(f"programs {', '.join(stuck)} did not stop within "
                              f"{self.wall_timeout_s:g} s")

    def __enter__(self) -> Hosts:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
