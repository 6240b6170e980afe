"""Seeded fuzzing of the input boundary (``tests/test_fuzz.py``, ``scripts/checks/fuzz_inputs.py``).

A case mutates one to three values of a valid document (or adds, drops or nests one) with a value
a hostile or careless user could write: huge integer literals, NaN, infinities, subnormals,
strings, booleans, empty and deeply nested arrays, long strings. It is written as TOML and run
through the command line in this process (`run_case`); it must end in exit 0, 1 or 2 with at most
one message, never a traceback, a hang, a floating-point warning or an overwritten input.

The seeds: the shipped scenarios ``insertion``, ``rotating_field`` and ``fig7_unreinforced`` with
the two-segment design inlined, so the design is fuzzed too (`scenario_seed_documents`), and the
shipped paths ``j_curve`` and ``arcs_3d`` plus a four-point polyline (`path_seed_documents`).
"""

from __future__ import annotations

import copy
import hashlib
import signal
import tomllib
import warnings
from pathlib import Path

import numpy as np

from tentacle_sim.shipped import DEFAULT_DESIGN, PATHS_DIR, SCENARIOS_DIR

__all__ = ["SECONDS_PER_CASE", "FUZZ_DESIGN", "junk_value", "leaves", "mutate", "dumps",
           "scenario_seed_documents", "path_seed_documents", "case_argv", "run_case"]

SECONDS_PER_CASE = 20
"""A case still running after this many seconds is a hang."""

FUZZ_DESIGN = DEFAULT_DESIGN
"""The design inlined into the scenario seeds and planned along the path cases (two-segment)."""

_NESTED = [[[[[[[[[[[[[[[[[[[[1.0]]]]]]]]]]]]]]]]]]]]

_JUNK = [
    0, -1, 1, 10**30, -(10**30), 1e308, -1e308, 5e-324, float("nan"), float("inf"), float("-inf"),
    1e-12, 1e12, "x", "", "a" * 5000, True, False, [], [1.0], [1.0, 2.0], [[1.0, 2.0], [3.0]],
    _NESTED, {}, {"x": 1}, [float("nan")] * 3, [1e308] * 3, [0.0, 0.0, 0.0], list(range(2000)),
    "../../escape", "a/b", "magnet_1", "clamp", "tip", "line\nbreak",
]

_HUGE = "1000000000000000000000000000000"  # str(10**30): replaced by a literal beyond 64 bits


def junk_value(rng: np.random.Generator):
    """One hostile value (a fresh copy)."""
    return copy.deepcopy(_JUNK[rng.integers(len(_JUNK))])


def leaves(doc, prefix=()):
    """Every (path, value) of a nested dict/list document, parents before children."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield prefix + (k,), v
            yield from leaves(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield prefix + (i,), v
            yield from leaves(v, prefix + (i,))


def _set(doc, path, value, *, delete=False):
    node = doc
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value


def mutate(doc: dict, rng: np.random.Generator) -> dict:
    """One to three mutations of a copy of ``doc`` (drop a value, add an unknown key, or replace a
    value with `junk_value`)."""
    doc = copy.deepcopy(doc)
    for _ in range(1 + rng.integers(3)):
        found = list(leaves(doc))
        if not found:
            break
        path, _ = found[rng.integers(len(found))]
        action = rng.integers(10)
        if action == 0:
            _set(doc, path, None, delete=True)
        elif action == 1:
            doc[f"unknown_{rng.integers(100)}"] = junk_value(rng)
        else:
            _set(doc, path, junk_value(rng))
    return doc


def dumps(doc) -> str | None:
    """TOML text, with a literal beyond 64 bits where the document holds 10**30 (tomli_w refuses
    those); None when TOML cannot hold a value at its place."""
    import tomli_w

    try:
        return tomli_w.dumps(doc).replace(_HUGE, "1" + "0" * 400)
    except (TypeError, ValueError):
        return None


def scenario_seed_documents() -> list[dict]:
    """Three shipped scenarios, each with `FUZZ_DESIGN` inlined as its ``[design]`` table."""
    design = tomllib.loads(FUZZ_DESIGN.read_text())
    docs = []
    for name in ("insertion", "rotating_field", "fig7_unreinforced"):
        doc = tomllib.loads((SCENARIOS_DIR / f"{name}.toml").read_text())
        doc["scenario"].pop("design", None)
        doc["design"] = copy.deepcopy(design)  # inline: the design is fuzzed too
        docs.append(doc)
    return docs


def path_seed_documents() -> list[dict]:
    """The shipped paths ``j_curve`` and ``arcs_3d`` and a four-point polyline."""
    docs = [tomllib.loads((PATHS_DIR / f"{n}.toml").read_text()) for n in ("j_curve", "arcs_3d")]
    docs.append({"path": {"points": [[0.0, 0.0, 0.0], [0.0, 0.0, -0.01], [0.005, 0.0, -0.03],
                                     [0.01, 0.0, -0.05]]}})
    return docs


def case_argv(kind: str, file: Path, out: Path | None = None) -> tuple[list[str], list[Path]]:
    """Command line of a fuzzed file and the inputs it must leave alone (`run_case`'s arguments).

    ``kind = "scenario"``: ``check FILE`` (which also compiles the model); ``"path"``: ``plan
    FUZZ_DESIGN FILE --steps 1 --out OUT --quiet`` (``out`` required).
    """
    if kind == "scenario":
        return ["check", str(file)], [file]
    if kind == "path":
        if out is None:
            raise ValueError("a path case needs out (the plan's output file)")
        return (["plan", str(FUZZ_DESIGN), str(file), "--steps", "1", "--out", str(out), "--quiet"],
                [file, FUZZ_DESIGN])
    raise ValueError(f"kind: expected 'scenario' or 'path', found {kind!r}")


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang()


def run_case(argv: list[str], inputs, seconds: int = SECONDS_PER_CASE) -> tuple[int | None, str]:
    """Run ``tentacle-sim ARGV`` in this process: its exit code and what went wrong ("" if nothing).

    What goes wrong: ``"hang"`` (still running after ``seconds``; SIGALRM, so the main thread
    only), an exception's ``"Type: message"``, a ``"RuntimeWarning: ..."``, ``"input NAME
    overwritten"`` (a file of ``inputs`` changed) or ``"exit N"`` for N not in 0, 1, 2.
    """
    from tentacle_sim.cli import main

    before = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in inputs}
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(seconds)
    caught = warnings.catch_warnings(record=True)
    seen = caught.__enter__()
    warnings.simplefilter("always", RuntimeWarning)
    try:
        code = main(argv)
    except _Hang:
        return None, "hang"
    except SystemExit as exc:  # argparse: exit 2 with its usage message
        code = exc.code
    except Exception as exc:  # noqa: BLE001 - a traceback is what the fuzzer looks for
        return None, f"{type(exc).__name__}: {exc}"[:300]
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
        caught.__exit__(None, None, None)
    noisy = [w for w in seen if issubclass(w.category, RuntimeWarning)]
    if noisy:  # a warning printed before the one-line message is noise the user must read
        return code, f"RuntimeWarning: {noisy[0].message}"
    for p, digest in before.items():
        if hashlib.sha256(p.read_bytes()).hexdigest() != digest:
            return code, f"input {p.name} overwritten"
    if code not in (0, 1, 2):
        return code, f"exit {code}"
    return code, ""
