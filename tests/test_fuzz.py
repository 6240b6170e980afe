"""Seeded fuzzing of the input boundary: malformed scenario files (with inline designs), path files
and argument lists must end in exit 0, 1 or 2 with at most one message, never a traceback, a hang
or a crash, and never overwrite an input.

The mutations, the seed documents and the in-process run of a case are `tentacle_sim.testing.fuzz`
(shared with scripts/checks/fuzz_inputs.py, which runs more of them). `FUZZ_CASES` cases run in
under a minute.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tentacle_sim.testing.fuzz import (case_argv, dumps, mutate, path_seed_documents, run_case,
                                       scenario_seed_documents)

ROOT = Path(__file__).resolve().parents[1]
FUZZ_CASES = 400
PATH_CASES = 80


def test_fuzzed_scenarios_and_designs_never_crash(tmp_path, capsys):
    rng = np.random.default_rng(20261216)
    seeds = scenario_seed_documents()
    problems, tried = [], 0
    for case in range(FUZZ_CASES):
        doc = mutate(seeds[case % len(seeds)], rng)
        text = dumps(doc)
        if text is None:
            continue
        path = tmp_path / f"case_{case}.toml"
        path.write_text(text)
        tried += 1
        code, problem = run_case(*case_argv("scenario", path))
        if problem:
            problems.append(f"case {case}: {problem}")
    capsys.readouterr()
    assert tried > 0.8 * FUZZ_CASES
    assert not problems, "\n".join(problems[:20])


def test_fuzzed_path_files_never_crash(tmp_path, capsys):
    rng = np.random.default_rng(7)
    seeds = path_seed_documents()
    problems = []
    for case in range(PATH_CASES):
        text = dumps(mutate(seeds[case % len(seeds)], rng))
        if text is None:
            continue
        path = tmp_path / f"path_{case}.toml"
        path.write_text(text)
        code, problem = run_case(*case_argv("path", path, tmp_path / f"plan_{case}.toml"))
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
    code, problem = run_case(argv_tail, [])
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
        code, problem = run_case(argv, [design])
        assert code == 2 and not problem, (argv, problem)
    capsys.readouterr()
