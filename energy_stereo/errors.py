"""Exception types of energy-stereo.

Every error the library raises for bad input is an :class:`EnergyStereoError` (a ``ValueError``),
so callers and the command line can tell a user's mistake from a bug.
"""

from __future__ import annotations

__all__ = ["EnergyStereoError", "InputError", "OptionError"]


class EnergyStereoError(ValueError):
    """Base class of the errors raised for bad input."""


class InputError(EnergyStereoError):
    """An input array, file or argument is not valid (shape, dtype, range, format)."""


class OptionError(EnergyStereoError):
    """An unknown method or option, or an option with an invalid value."""
