"""Rename the stiffness cache's files to today's cache keys, without recomputing anything.

    python scripts/maintenance/rekey_stiffness_cache.py [CACHE_DIR]

Each file holds the inputs it was computed for; this recomputes their key
(`homogenization.cache.cache_key`) and moves the file there. Files whose inputs now share a key
(the same physics under another label or float spelling) are merged: the first one is kept, and
the script says which. Run it after a change of the key's definition that leaves METHOD_VERSION
(the numbers) unchanged.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tentacle_sim.homogenization.cache import DEFAULT_CACHE_DIR, cache_key, cache_path
from tentacle_sim.homogenization.section import METHOD_VERSION, HelixDesign


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("cache_dir", nargs="?", default=str(DEFAULT_CACHE_DIR),
                        help="stiffness cache folder (default: the shipped %(default)s)")
    folder = Path(parser.parse_args().cache_dir)
    if not folder.is_dir():
        print(f"{folder}: not a folder (expected a stiffness cache folder)", file=sys.stderr)
        return 2
    moved = kept = merged = 0
    for path in sorted(folder.glob("*.json")):
        data = json.loads(path.read_text())
        if data.get("method_version") != METHOD_VERSION:
            print(f"skip {path.name}: method version {data.get('method_version')} (not {METHOD_VERSION})")
            continue
        design = HelixDesign(**data["inputs"])
        mesh = data["mesh_level"]
        target = cache_path(design, mesh, folder)
        data["key"] = cache_key(design, mesh)
        if target == path:
            kept += 1
            continue
        if target.exists():
            print(f"merge {path.name} into {target.name} (same physical inputs)")
            path.unlink()
            merged += 1
            continue
        target.write_text(json.dumps(data, indent=1, sort_keys=True))
        path.unlink()
        moved += 1
    print(f"{moved} renamed, {kept} already current, {merged} merged")
    return 0


if __name__ == "__main__":
    sys.exit(main())
