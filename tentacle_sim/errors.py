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
        found_text = found if isinstance(found, str) and found.startswith("<") else _safe_repr(found)
        super().__init__(f"{_cut(self.source, MAX_SHOWN)}: {_cut(key, MAX_SHOWN)}: expected {expected}, "
                         f"found {_cut(found_text, MAX_SHOWN)}")


MAX_SHOWN = 200
"""Longest file name, key or value quoted back in a message [characters]."""


def _safe_repr(value: object) -> str:
    try:
        return repr(value)
    except (RecursionError, ValueError):  # a deeply nested list, or an int too long to print
        return f"<a {type(value).__name__} too large to show>"


def _cut(text: str, limit: int) -> str:
    """`text` with its middle replaced by an ellipsis when longer than `limit`; one line."""
    text = text.replace("\n", "\\n")
    if len(text) <= limit:
        return text
    half = (limit - 5) // 2
    return f"{text[:half]} ... {text[-half:]}"


class SimulationDiverged(TentacleSimError):
    """The state became non-finite; the message says when and where."""


class NotAvailableError(TentacleSimError):
    """A requested capability is not implemented in this build."""
