"""What every command of the stack shares (`basestation`, `host-ai`, `mrl-sim`): usage errors
are one line on stderr and exit status 2, the checked argument types (an output path is checked
when the arguments are parsed, before anything starts), and `stop_on_signals`, which turns
SIGINT and SIGTERM into an `Interrupted` exception so a command stops cleanly (summary printed,
files flushed) and exits with 128 + the signal's number.

It parses nothing itself and knows no command.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NoReturn

from protocol.addresses import parse_team_key
from protocol.portable import ROBOT_COUNT_MAX


class UsageError(Exception):
    pass


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error raises UsageError (the command prints it as one line, exit 2)."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def robot_count(text: str) -> int:
    value = int(text)
    if not 1 <= value <= ROBOT_COUNT_MAX:
        raise argparse.ArgumentTypeError(f"robots must be 1..{ROBOT_COUNT_MAX}, got {value}")
    return value


def robot_counts(text: str) -> list[int]:
    try:
        counts = [robot_count(part) for part in text.split(",") if part.strip()]
    except ValueError:
        counts = []
    if not counts:
        raise argparse.ArgumentTypeError(
            f"robots must be a comma-separated list of 1..{ROBOT_COUNT_MAX}, got {text!r}")
    return counts


def team_key_arg(text: str) -> int:
    """--team-key: protocol.addresses' team key, decimal or 0x hex."""
    try:
        return parse_team_key(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def positive_float(text: str) -> float:
    value = float(text)
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def output_path(text: str) -> Path:
    """A file a command will write: refused now (not after the run) when it cannot be."""
    path = Path(text)
    if not text:
        raise argparse.ArgumentTypeError("an output path must not be empty")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a directory")
    parent = path.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: no directory {parent}")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise argparse.ArgumentTypeError(f"{text}: not writable")
    return path


def image_path(text: str) -> Path:
    """An image file matplotlib can write (its type from the suffix), checked before the work
    that draws it."""
    path = output_path(text)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    formats = FigureCanvasAgg.get_supported_filetypes()
    if path.suffix.lstrip(".").lower() not in formats:
        raise argparse.ArgumentTypeError(f"{text}: not an image type matplotlib writes ({', '.join(sorted(formats))})")
    return path


def bounded_int(name: str, low: int, high: int) -> Callable[[str], int]:
    """An argparse type: a whole number low..high, the usage error naming `name`."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a whole number, got {text!r}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{name} must be {low}..{high}, got {value}")
        return value

    return parse


def finite_float(text: str) -> float:
    value = float(text)
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


class Interrupted(Exception):  # noqa: N818 - it is what happened, not an error
    """SIGINT or SIGTERM arrived (see stop_on_signals); `exit_status` is 128 + its number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.exit_status = 128 + signum


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise Interrupted in the main thread (each handler is
    restored afterwards). Outside the main thread it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise Interrupted(signum)

    previous = {signum: signal.signal(signum, handler) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)
