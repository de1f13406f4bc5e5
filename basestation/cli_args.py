"""Argument handling every command of the stack shares (`basestation`, `host-ai`, `mrl-sim`):
usage errors are one line on stderr and exit status 2, and the checked argument types.

It parses nothing itself and knows no command.
"""

from __future__ import annotations

import argparse
from typing import NoReturn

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
        return [robot_count(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"robots must be a comma-separated list of 1..{ROBOT_COUNT_MAX}, got {text!r}") from None


def positive_float(text: str) -> float:
    value = float(text)
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value
