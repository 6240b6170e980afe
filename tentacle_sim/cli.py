"""The `tentacle-sim` command line: a thin shell that parses, calls `run_*`, and reports errors.

Each subcommand lives in `tentacle_sim/commands/<name>.py` and exposes
``register(subparsers) -> None``, which adds its parser and sets ``func`` to a ``run(args) -> int``.
Heavy imports happen inside ``run``, so ``tentacle-sim --help`` starts fast.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from tentacle_sim.errors import SimulationDiverged, TentacleSimError

__all__ = ["main", "ArgumentParser", "COMMANDS"]

COMMANDS = ("replay", "check", "static", "sweep", "plan", "route", "ensemble", "homogenize", "design_sweep")
"""Subcommand modules under `tentacle_sim.commands`, in the order `--help` lists them."""

# A negative number in any notation (-2, -2.5, -.5, -2e-2) is a value, never an option.
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED = 0, 2, 3  # 1 (an expectation or a plan failed) is the commands' own


class ArgumentParser(argparse.ArgumentParser):
    """argparse that reads `-2e-2` as a number and reports errors with exit code 2."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER


def build_parser(only: str | None = None) -> ArgumentParser:
    """The command line's parser: every subcommand, or only the module `only` (of `COMMANDS`), so that
    running one command imports no other command's module."""
    parser = ArgumentParser(
        prog="tentacle-sim",
        description="Simulate magnetically actuated, fibre-reinforced soft tentacles (SI units).",
    )
    from tentacle_sim import __version__

    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=ArgumentParser)
    for name in COMMANDS if only is None else (only,):
        importlib.import_module(f"tentacle_sim.commands.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    _no_gl_on_import()
    words = sys.argv[1:] if argv is None else list(argv)
    named = words[0].replace("-", "_") if words else None
    parser = build_parser(named if named in COMMANDS else None)
    args = parser.parse_args(words)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # output piped into `head` and friends: end quietly
        _silence_stdout()
        return EXIT_OK
    except SimulationDiverged as exc:
        print(f"tentacle-sim: simulation diverged: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    except TentacleSimError as exc:
        print(f"tentacle-sim: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:  # a file we were told to write could not be (checked up front where we can)
        where = f"{exc.filename}: " if exc.filename else "writing an output file: "
        print(f"tentacle-sim: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("tentacle-sim: interrupted", file=sys.stderr)
        return 130


def _no_gl_on_import() -> None:
    """Keep `import mujoco` from loading GLFW (a tenth of a second of a replay's start-up).

    The commands render only through `tentacle_sim.recorders.offscreen`, which picks its own backend
    when a video is asked for (``MUJOCO_GL`` = ``egl``, ``osmesa`` or ``glfw`` is still honoured there);
    a ``MUJOCO_GL`` the user set is left as it is.
    """
    import os

    if "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "disable")


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
