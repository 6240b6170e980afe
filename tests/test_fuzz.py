"""Seeded fuzzing of the input boundary: malformed scenario files (with inline designs), path files
and argument lists must end in exit 0, 1 or 2 with at most one message, never a traceback, a hang
or a crash, and never overwrite an input.

Each case mutates one value of a valid document (or adds, drops or nests one) with a value a
hostile or careless user could write: huge integer literals, NaN, infinities, subnormals, strings,
booleans, empty and deeply nested arrays, long strings. `FUZZ_CASES` cases run in under a minute.
"""

from __future__ import annotations

import copy
import hashlib
import signal
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from tentacle_sim.cli import main

ROOT = Path(__file__).resolve().parents[1]
FUZZ_CASES = 400
PATH_CASES = 80
SECONDS_PER_CASE = 20

_NESTED = [[[[[[[[[[[[[[[[[[[[1.0]]]]]]]]]]]]]]]]]]]]


def _junk(rng: np.random.Generator):
    choices = [
        0, -1, 1, 10**30, -(10**30), 1e308, -1e308, 5e-324, float("nan"), float("inf"), float("-inf"),
        1e-12, 1e12, "x", "", "a" * 5000, True, False, [], [1.0], [1.0, 2.0], [[1.0, 2.0], [3.0]],
        _NESTED, {}, {"x": 1}, [float("nan")] * 3, [1e308] * 3, [0.0, 0.0, 0.0], list(range(2000)),
        "../../escape", "a/b", "magnet_1", "clamp", "tip", "line\nbreak",
    ]
    return copy.deepcopy(choices[rng.integers(len(choices))])


def _leaves(doc, prefix=()):
    """Every (path, value) of a nested dict/list document."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield prefix + (k,), v
            yield from _leaves(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield prefix + (i,), v
            yield from _leaves(v, prefix + (i,))


def _set(doc, path, value, *, delete=False):
    node = doc
    for key in path[:-1]:
        node = node[key]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value


def _mutate(doc: dict, rng: np.random.Generator) -> dict:
    """One to three mutations of a copy of `doc`."""
    doc = copy.deepcopy(doc)
    for _ in range(1 + rng.integers(3)):
        leaves = list(_leaves(doc))
        if not leaves:
            break
        path, _ = leaves[rng.integers(len(leaves))]
        action = rng.integers(10)
        if action == 0:
            _set(doc, path, None, delete=True)
        elif action == 1:
            doc[f"unknown_{rng.integers(100)}"] = _junk(rng)
        else:
            _set(doc, path, _junk(rng))
    return doc


def _dumps(doc) -> str | None:
    """TOML text, with a literal beyond 64 bits where the document holds one (tomli_w refuses them)."""
    big = "1" + "0" * 400
    try:
        return tomli_w.dumps(doc).replace("1000000000000000000000000000000", big)
    except (TypeError, ValueError):  # a value TOML cannot hold at that place
        return None


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang()


def _seed_documents() -> list[dict]:
    design = tomllib.loads((ROOT / "models" / "designs" / "two_segment_unreinforced.toml").read_text())
    docs = []
    for name in ("insertion", "rotating_field", "fig7_unreinforced"):
        doc = tomllib.loads((ROOT / "models" / "scenarios" / f"{name}.toml").read_text())
        doc["scenario"].pop("design", None)
        doc["design"] = copy.deepcopy(design)  # inline: the design is fuzzed too
        docs.append(doc)
    return docs


def _run_case(argv, inputs) -> tuple[int | None, str]:
    """Exit code and what went wrong (empty when the case behaved)."""
    before = {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in inputs}
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(SECONDS_PER_CASE)
    caught = warnings.catch_warnings(record=True)
    seen = caught.__enter__()
    warnings.simplefilter("always", RuntimeWarning)
    try:
        code = main(argv)
    except _Hang:
        return None, "hang"
    except SystemExit as exc:  # argparse: exit 2 with its usage message
        code = exc.code
    except Exception as exc:  # noqa: BLE001 - a traceback is what this test looks for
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


def test_fuzzed_scenarios_and_designs_never_crash(tmp_path, capsys):
    rng = np.random.default_rng(20261216)
    seeds = _seed_documents()
    problems, tried = [], 0
    for case in range(FUZZ_CASES):
        doc = _mutate(seeds[case % len(seeds)], rng)
        text = _dumps(doc)
        if text is None:
            continue
        path = tmp_path / f"case_{case}.toml"
        path.write_text(text)
        tried += 1
        code, problem = _run_case(["check", str(path)], [path])
        if problem:
            problems.append(f"case {case}: {problem}")
    capsys.readouterr()
    assert tried > 0.8 * FUZZ_CASES
    assert not problems, "\n".join(problems[:20])


def test_fuzzed_path_files_never_crash(tmp_path, capsys):
    rng = np.random.default_rng(7)
    seeds = [tomllib.loads((ROOT / "models" / "paths" / f"{n}.toml").read_text()) for n in ("j_curve", "arcs_3d")]
    seeds.append({"path": {"points": [[0.0, 0.0, 0.0], [0.0, 0.0, -0.01], [0.005, 0.0, -0.03], [0.01, 0.0, -0.05]]}})
    design = ROOT / "models" / "designs" / "two_segment_unreinforced.toml"
    problems = []
    for case in range(PATH_CASES):
        text = _dumps(_mutate(seeds[case % len(seeds)], rng))
        if text is None:
            continue
        path = tmp_path / f"path_{case}.toml"
        path.write_text(text)
        out = tmp_path / f"plan_{case}.toml"
        code, problem = _run_case(["plan", str(design), str(path), "--steps", "1", "--out", str(out), "--quiet"],
                                  [path, design])
        if problem:
            problems.append(f"case {case}: {problem}")
    capsys.readouterr()
    assert not problems, "\n".join(problems[:20])


@pytest.mark.parametrize("argv_tail", [
    ["plan", "--b-max", "1e400"], ["plan", "--steps", "-5"], ["plan", "--speed", "0"], ["plan", "--tolerance", "nan"],
    ["plan", "--out", ""], ["plan", "--plot", "/"], ["static", "--field", "nan", "0", "0"],
    ["static", "--field", "1e400", "0", "0"], ["static", "--mjcf", ""], ["sweep", "--step", "0"],
    ["sweep", "--from", "-1e400"], ["sweep", "--csv", ""], ["replay", "/dev/null"], ["check", "/dev/zero"],
    ["check", "/"], ["homogenize", "--helices", "-2"], ["design-sweep", "--processes", "0"],
])
def test_fuzzed_arguments_exit_cleanly(argv_tail, capsys):
    code, problem = _run_case(argv_tail, [])
    err = capsys.readouterr().err
    assert not problem, problem
    assert code == 2, (code, err)
    assert "Traceback" not in err and err.count("\n") <= 3


def test_outputs_that_are_inputs_under_another_name_are_refused(tmp_path, capsys):
    design = tmp_path / "design.toml"
    design.write_bytes((ROOT / "models" / "designs" / "two_segment_unreinforced.toml").read_bytes())
    link = tmp_path / "hard_link.toml"
    link.hardlink_to(design)
    for argv in (["static", str(design), "--mjcf", str(link)],
                 ["sweep", str(design), "--csv", str(link), "--from", "0", "--to", "0.001"],
                 ["plan", str(design), str(ROOT / "models" / "paths" / "j_curve.toml"), "--out", str(link)]):
        code, problem = _run_case(argv, [design])
        assert code == 2 and not problem, (argv, problem)
    capsys.readouterr()
