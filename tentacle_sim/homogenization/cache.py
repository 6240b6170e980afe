"""JSON cache of homogenization results.

Two folders are looked in, in order: the user cache (``$TENTACLE_SIM_STIFFNESS_CACHE`` if set, else
the platform's user cache folder, e.g. ``~/.cache/tentacle_sim/stiffness`` on Linux), where new
results are written, and the results shipped with the package (``models/stiffness/``), which are
only read. An explicit ``cache_dir`` replaces both.

A result is stored in ``<cache_dir>/<key>.json`` where the key is a SHA-256 of the physical inputs
(the validated ``HelixDesign`` without its labels, every number rounded to 12 significant digits),
the mesh level and ``METHOD_VERSION``; the file holds the inputs and the result, so a known design
is never recomputed and a file says what it is. ``fiber = "PLA"`` and ``fiber_modulus = 2.4e9``
are one entry; so are ``750e-6`` and ``0.0007500000000000001``.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Callable, Mapping

from tentacle_sim.homogenization.section import (
    METHOD_VERSION,
    HelixDesign,
    HomogenizationResult,
    homogenize_design,
    make_design,
)
from tentacle_sim.materials import Elastomer
from tentacle_sim.shipped import SHIPPED_STIFFNESS_DIR

__all__ = ["check_cache_dir", "DEFAULT_CACHE_DIR", "user_cache_dir", "cache_key", "cache_path", "cached_homogenize",
           "section_stiffness_for", "load_cached", "store_result"]

DEFAULT_CACHE_DIR = SHIPPED_STIFFNESS_DIR
"""The shipped results (read-only): ``models/stiffness``."""

CACHE_ENV = "TENTACLE_SIM_STIFFNESS_CACHE"


def user_cache_dir() -> Path:
    """Folder new results are written to: ``$TENTACLE_SIM_STIFFNESS_CACHE``, else the user cache."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    import platformdirs

    return platformdirs.user_cache_path("tentacle_sim", appauthor=False) / "stiffness"


def _lookup_dirs(cache_dir) -> list[Path]:
    if cache_dir is not None:
        return [Path(cache_dir)]
    return [user_cache_dir(), DEFAULT_CACHE_DIR]


LABELS = ("elastomer", "fiber")
"""``HelixDesign`` fields that name things and change no number: not part of the key."""


def _canonical(value):
    """A number as 12 significant digits (float noise from unit conversions is not a new input)."""
    if isinstance(value, float):
        return f"{value:.12g}"
    return value


TRUSS_SILENT = ("fiber_model", "fiber_poisson")
"""Fields a truss design leaves out of its key: a truss has no use for nu_f (and its model is
named by the rest of the key being that of a truss: METHOD_VERSION 2 keys carried neither)."""


def _key_payload(design: HelixDesign, mesh) -> dict:
    silent = LABELS + (TRUSS_SILENT if design.fiber_model == "truss" else ())
    inputs = {k: _canonical(v) for k, v in sorted(design.to_dict().items()) if k not in silent}
    return {"inputs": inputs, "mesh": mesh, "method_version": METHOD_VERSION}


def cache_key(design: HelixDesign, mesh="default") -> str:
    """Hex SHA-256 (first 20 digits) of every input, the mesh level and the method version."""
    blob = json.dumps(_key_payload(design, mesh), sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:20]


def cache_path(design: HelixDesign, mesh="default", cache_dir=None) -> Path:
    """File a result for ``design`` is (or would be) written to (``cache_dir`` or the user cache)."""
    folder = Path(cache_dir) if cache_dir is not None else user_cache_dir()
    return folder / _file_name(design, mesh)


def _file_name(design: HelixDesign, mesh) -> str:
    name = "unreinforced" if design.helices == 0 else f"N{design.helices}"
    return f"{name}-{cache_key(design, mesh)}.json"


def load_cached(design: HelixDesign, mesh="default", cache_dir=None):
    """The cached result or None."""
    tic = time.perf_counter()
    name, key = _file_name(design, mesh), cache_key(design, mesh)
    for folder in _lookup_dirs(cache_dir):
        try:
            with open(folder / name) as fh:
                data = json.load(fh)
        except (OSError, json.JSONDecodeError):
            continue
        if data.get("key") == key and data.get("method_version") == METHOD_VERSION:
            return HomogenizationResult.from_dict({**data["result"], "from_cache": True,
                                                   "lookup_s": time.perf_counter() - tic})
    return None


def store_result(design: HelixDesign, mesh, result: HomogenizationResult, cache_dir) -> Path:
    path = cache_path(design, mesh, cache_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"key": cache_key(design, mesh), "method_version": METHOD_VERSION,
            "inputs": design.to_dict(), "mesh_level": mesh,
            "result": {k: v for k, v in result.to_dict().items()
                       if k not in ("from_cache", "lookup_s")}}
    # atomic: write a temp file in the same folder, then rename (parallel workers are safe)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".json", dir=path.parent)
    with os.fdopen(fd, "w") as fh:
        json.dump(data, fh, indent=1, sort_keys=True)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)
    return path


def check_cache_dir(cache_dir, source: str = "homogenize", keys: Mapping[str, str] | None = None) -> None:
    """Raise ``InputError`` (key "cache_dir") where an explicit ``cache_dir``, or a folder above
    it, exists and is not a folder: found before any work, not when the result is stored."""
    if cache_dir is None:
        return
    from tentacle_sim.errors import InputError

    folder = Path(cache_dir)
    for up in (folder, *folder.parents):
        if up.exists():
            if not up.is_dir():
                raise InputError(source, (keys or {}).get("cache_dir", "cache_dir"),
                                 "a folder (or a path where one can be made)",
                                 str(folder) if up == folder else f"<{folder}: {up} is a file>")
            return


def cached_homogenize(elastomer: Elastomer, *, mesh="default", cache_dir=None,
                      use_cache: bool = True, source: str = "homogenize",
                      keys: Mapping[str, str] | None = None,
                      progress: Callable[[str], None] | None = None,
                      solver: str = "auto",
                      notice: Callable[[str], None] | None = None,
                      **design_kwargs) -> HomogenizationResult:
    """``homogenize`` with a JSON cache: a known design is read back, not recomputed.

    Args:
        elastomer: Matrix material.
        mesh: Mesh level (part of the key).
        cache_dir: Folder to read and write; default: read the user cache, then the shipped
            results, write the user cache (see the module docstring).
        use_cache: False computes and does not read the cache (the result is still stored).
        source, keys: For error messages (see ``make_design``).
        progress: Solver stage callback.
        solver: Sparse solver (``solver.SOLVERS``; not part of the key).
        notice: Called with a line announcing a solve beyond ``cost.BUDGET_SECONDS`` or
            ``cost.BUDGET_BYTES`` before it starts (default: a ``cost.CostWarning``).
        **design_kwargs: ``diameter, helices, angle, fiber_diameter, fiber_modulus, fiber,
            helix_radius, ring_spacing, layout, fiber_model, fiber_poisson`` as for
            ``homogenize``.

    Raises:
        InputError: an invalid design or mesh, a ``cache_dir`` that is a file (before any
            work), or a cell this machine cannot solve (``cost.check_cost``).
    """
    from tentacle_sim.homogenization.cell import check_mesh

    check_cache_dir(cache_dir, source, keys)
    design = make_design(elastomer, source=source, keys=keys, **design_kwargs)
    check_mesh(mesh, source, keys)
    if use_cache:
        hit = load_cached(design, mesh, cache_dir)
        if hit is not None:
            return hit
    result = homogenize_design(design, mesh=mesh, progress=progress, solver=solver, notice=notice,
                               source=source, keys=keys)
    try:
        store_result(design, mesh, result, cache_dir)
    except OSError:
        pass  # a read-only cache is not an error; the result is still returned
    return result


def section_stiffness_for(elastomer: Elastomer, reinforcement: Mapping | None = None, *,
                          diameter: float | None = None, mesh="default", cache_dir=None,
                          source: str = "design", prefix: str = "reinforcement"
                          ) -> HomogenizationResult:
    """Section stiffness for a design-file reinforcement table (what the simulator calls).

    Args:
        elastomer: Matrix material.
        reinforcement: Mapping with ``helices`` and, when N > 0, ``angle`` [rad] or
            ``angle_deg`` [deg], ``fiber_diameter`` [m], ``fiber_modulus`` [Pa] and/or
            ``fiber`` (name), optional ``helix_radius`` [m], ``ring_spacing`` [m], ``layout``
            ("nested" or "coincident"), ``fiber_model`` ("truss" or "beam"),
            ``fiber_poisson`` [-]. None or
            ``helices = 0``: unreinforced.
        diameter: Section diameter [m] (default 6 mm).
        mesh: Mesh level.
        cache_dir: Cache folder.
        source: Design file name (named in error messages).
        prefix: Table name in the design file, prefixed to keys in error messages.
    """
    import math

    from tentacle_sim.errors import InputError
    from tentacle_sim.homogenization.section import DEFAULT_DIAMETER

    r = dict(reinforcement or {})
    allowed = {"helices", "angle", "angle_deg", "fiber_diameter", "fiber_modulus", "fiber",
               "helix_radius", "ring_spacing", "layout", "fiber_model", "fiber_poisson"}
    for k in r:
        if k not in allowed:
            raise InputError(source, f"{prefix}.{k}", f"one of {sorted(allowed)}", k)
    if "angle_deg" in r:
        if "angle" in r:
            raise InputError(source, f"{prefix}.angle_deg", "angle or angle_deg, not both",
                             r["angle_deg"])
        try:
            r["angle"] = math.radians(float(r.pop("angle_deg")))
        except (TypeError, ValueError):
            raise InputError(source, f"{prefix}.angle_deg", "a number of degrees",
                             reinforcement["angle_deg"]) from None
        angle_key = f"{prefix}.angle_deg"
    else:
        angle_key = f"{prefix}.angle"
    keys = {k: f"{prefix}.{k}" for k in allowed}
    keys["angle"] = angle_key
    return cached_homogenize(elastomer, mesh=mesh, cache_dir=cache_dir, source=source, keys=keys,
                             diameter=DEFAULT_DIAMETER if diameter is None else diameter,
                             helices=r.get("helices", 0), **{k: v for k, v in r.items()
                                                             if k != "helices"})
