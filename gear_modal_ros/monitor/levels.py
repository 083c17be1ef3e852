"""The one level type: OK, WARN, ERROR, STALE (the diagnostic_msgs/DiagnosticStatus values)."""
from __future__ import annotations

from enum import IntEnum

__all__ = ['Level', 'level_name', 'START']

#: the "old" level of a mode's first state (no state before it)
START = -1


class Level(IntEnum):
    """Graded state of a mode; the values are DiagnosticStatus levels (OK 0 ... STALE 3)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


def level_name(level: int) -> str:
    """Name of a level value; ``START`` for :data:`START`, the number for anything else."""
    if level == START:
        return 'START'
    try:
        return Level(level).name
    except ValueError:
        return str(level)
