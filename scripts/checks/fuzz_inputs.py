"""The seeded input fuzzer of tests/test_fuzz.py, with a count of what it found.

    python scripts/fuzz_inputs.py [--scenarios 2000] [--paths 300] [--seed 1]

Mutated scenario files (with inline designs) go through `tentacle-sim check` (which also compiles
the model), mutated path files through `tentacle-sim plan --steps 1`. Prints the inputs tried,
the exit codes, and the tracebacks, hangs and overwritten inputs (each should be 0).
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import io
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import test_fuzz as fuzz  # noqa: E402  (the cases and the checks live with the test)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", type=int, default=2000)
    parser.add_argument("--paths", type=int, default=300)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    tmp = Path(tempfile.mkdtemp(prefix="fuzz-"))
    design = ROOT / "models" / "designs" / "two_segment_unreinforced.toml"
    scenario_seeds = fuzz._seed_documents()
    path_seeds = [fuzz.tomllib.loads((ROOT / "models" / "paths" / f"{n}.toml").read_text())
                  for n in ("j_curve", "arcs_3d")]
    codes, problems, tried = collections.Counter(), collections.Counter(), 0
    cases = [("scenario", i) for i in range(args.scenarios)] + [("path", i) for i in range(args.paths)]
    for kind, i in cases:
        seeds = scenario_seeds if kind == "scenario" else path_seeds
        text = fuzz._dumps(fuzz._mutate(seeds[i % len(seeds)], rng))
        if text is None:
            continue
        file = tmp / f"{kind}_{i}.toml"
        file.write_text(text)
        argv = (["check", str(file)] if kind == "scenario" else
                ["plan", str(design), str(file), "--steps", "1", "--out", str(tmp / f"out_{i}.toml"), "--quiet"])
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            code, problem = fuzz._run_case(argv, [file, design])
        tried += 1
        codes[code] += 1
        if problem:
            kind_of = ("hang" if problem == "hang" else "overwritten" if "overwritten" in problem
                       else "warning" if problem.startswith("RuntimeWarning") else "traceback")
            problems[kind_of] += 1
            print(f"{kind} case {i}: {problem}")
    print(f"{tried} inputs tried; exit codes {dict(sorted(codes.items(), key=str))}; "
          f"tracebacks {problems['traceback']}, floating-point warnings {problems['warning']}, hangs {problems['hang']}, "
          f"inputs overwritten {problems['overwritten']}")


if __name__ == "__main__":
    main()
