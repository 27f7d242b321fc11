"""Exceptions of spherocyl.

Every error the package raises derives from :class:`SpherocylError`. Bad input (a parameter
out of range, an array of the wrong shape, an unknown configuration key) is an
:class:`InvalidParameterError`, which is also a :class:`ValueError`; a failure while running
(a state that blew up, a file that cannot be written) is a :class:`SimulationError`, which is
also a :class:`RuntimeError`. The message is the engine's, naming the parameter and its range.
"""


class SpherocylError(Exception):
    """Base class of every spherocyl error."""


class InvalidParameterError(SpherocylError, ValueError):
    """A parameter, array or configuration key is invalid."""


class SimulationError(SpherocylError, RuntimeError):
    """A run failed (numerical instability, output error, ...)."""
