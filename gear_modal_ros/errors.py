"""One exception hierarchy for every user mistake the package can name.

Every error a user can cause (a model file, a parameter, a bag, a setting) is a
:class:`GearModalError`, a ``ValueError``, so callers that already catch ``ValueError`` keep
working and the command line turns any of them into one line and exit code 2. The subclass
says which kind of input was wrong; the message says which field and why.
"""
from __future__ import annotations

__all__ = ['GearModalError', 'SystemMatrixError', 'GearDataError', 'ModelError',
           'SettingsError', 'BagError', 'ReplayError', 'FleetError']


class GearModalError(ValueError):
    """Base of every error this package raises for bad input; the message names the input."""


class SystemMatrixError(GearModalError):
    """A system matrix is malformed (shape, symmetry, definiteness)."""


class GearDataError(GearModalError):
    """Gear geometry or material data that cannot describe a real gear pair."""


class ModelError(GearModalError):
    """A model file or model dictionary is invalid; the message names the key (file:path)."""


class SettingsError(GearModalError):
    """A monitor setting or ROS parameter is out of range or inconsistent with another."""


class BagError(GearModalError, OSError):
    """A bag cannot be read or written as asked (missing, already there, no such topic).

    Also an ``OSError``, as a missing or existing path is one."""


class ReplayError(BagError):
    """A bag cannot be replayed (no usable speed topic, a type mismatch); the message says why."""


class FleetError(GearModalError):
    """A fleet file is invalid; the message names the entry."""
