"""Download and venv size of installing tentacle_sim (or an older checkout) into a fresh venv.

    python scripts/benchmarks/install_footprint.py [SOURCE] [--extras fe,video]

SOURCE is a project folder (default: this repository). The script makes a new venv in a temporary
folder, downloads what ``pip install SOURCE[extras]`` needs (``pip download``, so the count is the
same whether or not pip's cache has the files), installs it, and prints the downloaded and the
installed megabytes. The README's install-size figures come from this script.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
"""This repository (the script is in scripts/benchmarks/)."""


def _megabytes(path: Path) -> float:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file() and not p.is_symlink()) / 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("source", nargs="?", default=str(REPO))
    ap.add_argument("--extras", default="", help="comma-separated extras, e.g. fe,video")
    args = ap.parse_args()
    spec = args.source + (f"[{args.extras}]" if args.extras else "")
    with tempfile.TemporaryDirectory() as tmp:
        venv, downloads = Path(tmp) / "venv", Path(tmp) / "downloads"
        subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
        empty = _megabytes(venv)
        pip = [str(venv / "bin" / "python"), "-m", "pip", "-q"]
        subprocess.run([*pip, "download", "-d", str(downloads), spec], check=True)
        # the project's own sdist or wheel is not a download a user makes
        own = sum(p.stat().st_size for p in downloads.glob("tentacle_sim*")) / 1e6
        subprocess.run([*pip, "install", spec], check=True)
        print(f"{spec}: downloads {_megabytes(downloads) - own:.0f} MB in "
              f"{sum(1 for _ in downloads.iterdir())} files; venv {_megabytes(venv):.0f} MB "
              f"({_megabytes(venv) - empty:.0f} MB over an empty venv)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
