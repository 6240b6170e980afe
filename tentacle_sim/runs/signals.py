"""Stop signals for recordings: SIGINT (Ctrl-C) and, when asked, SIGTERM, raised as `KeyboardInterrupt`.

A run that stops on a signal must still close its recordings, so a stop signal is turned into an
exception that unwinds through the recorders' ``close``. `stop_on` routes other signals (SIGTERM)
the way Python routes SIGINT; `deferred` holds every such signal back while a file's state changes
(a chunk half-written would leave a file that no reader opens) and delivers it afterwards.
Handlers are swapped only in the main thread (the only one Python delivers signals to).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterable, Iterator

__all__ = ["SignalInterrupt", "stop_on", "deferred", "signal_of"]


class SignalInterrupt(KeyboardInterrupt):
    """A stop signal other than SIGINT, raised where Ctrl-C would raise `KeyboardInterrupt`.

    Attributes:
        signum: The signal number (for example ``signal.SIGTERM``).
    """

    def __init__(self, signum: int):
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum = int(signum)


_ROUTED: set[int] = set()
"""Signals `stop_on` has routed (their handler is `_raise_interrupt` while a block runs)."""


def _raise_interrupt(signum: int, frame) -> None:
    raise SignalInterrupt(signum)


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def signal_of(exc: KeyboardInterrupt) -> int:
    """The signal behind an interrupt: ``SignalInterrupt.signum``, else SIGINT."""
    return getattr(exc, "signum", int(signal.SIGINT))


@contextlib.contextmanager
def stop_on(signals: Iterable[int] = ()) -> Iterator[None]:
    """Within the block, each of `signals` raises `SignalInterrupt`; the previous handlers return after.

    Nothing changes outside the main thread or for an empty `signals`. SIGINT keeps Python's own
    handler (it already raises `KeyboardInterrupt`).
    """
    wanted = [s for s in dict.fromkeys(int(s) for s in signals) if s != signal.SIGINT]
    if not wanted or not _in_main_thread():
        yield
        return
    _ROUTED.update(wanted)
    previous = {s: signal.signal(s, _raise_interrupt) for s in wanted}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Hold back stop signals during the block, then deliver the first one that arrived.

    Held back: SIGINT while it has Python's default handler, and every signal routed by `stop_on`.
    Other handlers are left alone. Nested blocks defer to the outermost.
    """
    if not _in_main_thread():
        yield
        return
    held = [s for s in (signal.SIGINT, *_ROUTED)
            if signal.getsignal(s) is signal.default_int_handler or signal.getsignal(s) is _raise_interrupt]
    if not held:
        yield
        return
    received: list[int] = []
    previous = {s: signal.signal(s, lambda signum, frame: received.append(signum)) for s in held}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if received:
        previous[received[0]](received[0], None)

