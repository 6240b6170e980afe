"""The seeded input fuzzer of tests/test_fuzz.py, with a count of what it found.

    python scripts/checks/fuzz_inputs.py [--scenarios 2000] [--paths 300] [--seed 1]

Mutated scenario files (with inline designs) go through `tentacle-sim check` (which also compiles
the model), mutated path files through `tentacle-sim plan --steps 1`; the mutations, the seed
documents and the checks are `tentacle_sim.testing.fuzz`, as in the test. Prints the inputs tried,
the exit codes, and the tracebacks, hangs and overwritten inputs (each should be 0).
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import io
import tempfile
from pathlib import Path

import numpy as np

from tentacle_sim.testing.fuzz import (case_argv, dumps, mutate, path_seed_documents, run_case,
                                       scenario_seed_documents)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", type=int, default=2000)
    parser.add_argument("--paths", type=int, default=300)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    tmp = Path(tempfile.mkdtemp(prefix="fuzz-"))
    seed_docs = {"scenario": scenario_seed_documents(), "path": path_seed_documents()}
    codes, problems, tried = collections.Counter(), collections.Counter(), 0
    cases = [("scenario", i) for i in range(args.scenarios)] + [("path", i) for i in range(args.paths)]
    for kind, i in cases:
        seeds = seed_docs[kind]
        text = dumps(mutate(seeds[i % len(seeds)], rng))
        if text is None:
            continue
        file = tmp / f"{kind}_{i}.toml"
        file.write_text(text)
        argv, inputs = case_argv(kind, file, tmp / f"out_{i}.toml")
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            code, problem = run_case(argv, inputs)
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
