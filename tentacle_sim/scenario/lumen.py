"""A scenario's ``[lumen]`` table: the anatomy the tentacle moves in.

Schema::

    [lumen]
    file = "../anatomy/bronchial_tree.toml"   # a lumen file, relative to the scenario file

The lumen file (`tentacle_sim.anatomy.reader`) gives the centreline tree, or a mesh, and the wall's
contact properties. The introducer exit (the simulation's base position) must lie inside the lumen.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from tentacle_sim.anatomy.lumen import Lumen
from tentacle_sim.tomlio import TableReader

__all__ = ["read_lumen_table", "LUMEN_KEYS"]

LUMEN_KEYS = ("file",)


def read_lumen_table(t: TableReader, scenario_path: Path, base_position: np.ndarray) -> tuple[Lumen, Path]:
    """The lumen a scenario names, and its file; `InputError` naming the key otherwise."""
    from tentacle_sim.anatomy.reader import load_lumen

    t.check_keys(LUMEN_KEYS)
    if not t.has("file"):
        raise t.error("file", "a lumen file (path relative to the scenario file)", "<missing key>")
    file = Path(os.path.normpath(scenario_path.parent / t.string("file")))
    if not file.is_file():
        raise t.error("file", "an existing lumen file (path relative to the scenario file)", str(file))
    lumen = load_lumen(file)
    if not bool(np.all(lumen.contains(np.asarray(base_position, float).reshape(1, 3)))):
        raise t.error("file", "a lumen that contains the introducer exit (simulation.base_position "
                      f"{np.asarray(base_position).tolist()} m)", f"<{file.name}: the exit is outside it>")
    return lumen, file
