"""Exceptions a user can cause. The CLI turns each into one line on stderr and exit code 2."""

from __future__ import annotations

__all__ = ["TentacleSimError", "InputError", "SimulationDiverged", "NotAvailableError"]


class TentacleSimError(Exception):
    """Root of every error that tentacle_sim raises on purpose."""


class InputError(TentacleSimError):
    """A design, scenario or command-line value is malformed or inconsistent.

    Args:
        source: File path or other origin of the value (for example ``"--field"``).
        key: Dotted key inside the source (for example ``"segment[1].length"``).
        expected: What a valid value looks like.
        found: What was actually given (``repr``-ed into the message).
    """

    def __init__(self, source: str, key: str, expected: str, found: object):
        self.source = str(source)
        self.key = key
        self.expected = expected
        self.found = found
        found_text = found if isinstance(found, str) and found.startswith("<") else repr(found)
        super().__init__(f"{self.source}: {key}: expected {expected}, found {found_text}")


class SimulationDiverged(TentacleSimError):
    """The state became non-finite; the message says when and where."""


class NotAvailableError(TentacleSimError):
    """A requested capability is not implemented in this build."""
