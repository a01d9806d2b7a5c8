"""The exception types of twin.

Every error a user can cause by what they typed or wrote is a :class:`UsageError`:
the command line turns it into one line on stderr and exit status 2.
"""

__all__ = ["TwinError", "UsageError", "ScenarioError", "BackendError"]


class TwinError(Exception):
    """Base class of every error twin raises on purpose."""


class UsageError(TwinError):
    """Bad input: the message names what is wrong and what is allowed (exit status 2)."""


class ScenarioError(UsageError):
    """A scenario file or ``--set`` override is unknown, mistyped or out of range."""


class BackendError(UsageError):
    """No working offscreen rendering backend (EGL / OSMesa)."""
