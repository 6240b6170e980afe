"""Recompute every entry of a stiffness cache at today's METHOD_VERSION, from its stored inputs.

    python scripts/maintenance/recompute_stiffness_cache.py [CACHE_DIR] [--workers W] [--max-big 1]

Run after a METHOD_VERSION bump (the numbers a given input produces changed). Each file's
physical inputs are kept; the fibre model and the mesh level become today's defaults
(``DEFAULT_FIBER_MODEL``, mesh "default"), the fibre Poisson ratio the named fibre's (else the
default). Each new result is written under its new key before the stale file is removed, so an
interrupted run loses nothing: run it again and it skips what is done. Cells above
``BIG_DOFS`` unknowns (about 10 GiB of factorization each) run ``--max-big`` at a time, so two
of them never share a 24 GiB machine. Default CACHE_DIR: the shipped ``models/stiffness``.
The work is `tentacle_sim.homogenization.recompute.recompute`; exit 2 when CACHE_DIR is not a
folder.
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")


def main() -> int:
    from tentacle_sim.homogenization.recompute import recompute
    from tentacle_sim.shipped import SHIPPED_STIFFNESS_DIR

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cache_dir", nargs="?", default=str(SHIPPED_STIFFNESS_DIR))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-big", type=int, default=1)
    args = ap.parse_args()
    if args.workers < 1 or args.max_big < 1:
        ap.error("--workers and --max-big: expected integers >= 1")
    try:
        recompute(args.cache_dir, workers=args.workers, max_big=args.max_big)
    except NotADirectoryError as err:
        print(err, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
