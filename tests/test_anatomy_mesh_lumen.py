"""A lumen given only as a mesh: its centreline is extracted and rooted at the entry."""

from __future__ import annotations

import numpy as np
import pytest

from tentacle_sim.anatomy.reader import load_lumen
from tentacle_sim.errors import InputError
from tentacle_sim.shipped import MODELS_DIR

MESH = MODELS_DIR / "anatomy" / "meshes" / "curved_tube.stl"


def _lumen_file(tmp_path, extra=""):
    path = tmp_path / "mesh_only.toml"
    path.write_text(f'[lumen]\nname = "mesh_only"\nmesh = "{MESH}"\nmesh_scale = 0.001\n{extra}')
    return path


def test_mesh_only_lumen_is_rooted_at_the_default_entry(tmp_path):
    """The shipped curved tube (tree: 30 mm straight down from z = +10 mm, then a 60 mm-radius arc
    towards +x, radius 4 mm): the extracted root starts at the end nearest the origin, and the
    extracted centreline lies within 10 % of the radius of the shipped tree's."""
    lumen = load_lumen(_lumen_file(tmp_path))
    tree = load_lumen(MODELS_DIR / "anatomy" / "curved_tube.toml")
    root = lumen.root.points
    assert np.linalg.norm(root[0] - [0, 0, 0.010]) < np.linalg.norm(root[-1] - [0, 0, 0.010])
    inner = np.vstack([b.points for b in lumen.branches])
    ends = tree.root.points[[0, -1]]
    away = np.min(np.linalg.norm(inner[:, None, :] - ends[None], axis=2), axis=1) > 1.5 * 0.004
    inner = inner[away]  # 1.5 radii from the tree's ends (the mesh's caps lie beyond them)
    assert len(inner) > 100
    assert np.max(tree.distance(inner)) < 0.1 * 0.004


def test_entry_beside_a_tree_is_refused(tmp_path):
    path = tmp_path / "both.toml"
    text = (MODELS_DIR / "anatomy" / "curved_tube_mesh.toml").read_text().replace(
        'mesh = "', 'entry = [0.0, 0.0, 0.0]\nmesh = "')
    path.write_text(text.replace('"meshes/', f'"{MESH.parent}/'))
    with pytest.raises(InputError, match="entry"):
        load_lumen(path)
