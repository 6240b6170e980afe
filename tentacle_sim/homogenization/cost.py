"""What a cell's solve will cost, estimated from its counts (``cell.cell_size``) before any array
is made, and what is done about it:

* a cell whose estimated peak memory exceeds this machine's (``memory_limit``) is refused
  (``InputError`` naming the mesh, with the estimate, the limit and the remedy);
* a cell beyond ``BUDGET_SECONDS`` or ``BUDGET_BYTES`` (what an interactive run should take on
  a 2-core, 24 GiB machine) is announced, with the remedy, through ``notice`` before the work.

The constants are fitted to runs of the layered solver on the project's 2-core machine (one
solve at a time; default mesh, beam fibres unless said; the FE solve's time, ``runtime_s``, and
the peak RSS of the whole ``tentacle-sim homogenize`` command, whose wall time is 1-20 s more):

| cell | unknowns | fibre rows | wavenumbers | measured | estimated |
|---|---|---|---|---|---|
| 2 helices, 61.3 deg, 200 um, 1 GPa | 190,220 | 1,590 | 13 | 50 s, 2.4 GB | 50 s, 2.5 GB |
| the same, truss fibres | 190,220 | 265 | 13 | 17 s, 2.1 GB | 23 s, 2.1 GB |
| prototype (85 deg, 400 um PLA) | 79,256 | 4,122 | 6 | 56 s, 2.7 GB | 46 s, 2.8 GB |
| 8 helices, 70 deg, 200 um, 1 GPa | 47,552 | 2,382 | 4 | 13 s, 1.3 GB | 14 s, 1.4 GB |
| 61.3 deg cell, coarse mesh | 32,714 | 1,056 | 9 | 4 s, 0.55 GB | 6 s, 0.8 GB |

They are estimates to decide with, good to a factor of about 1.5. PARDISO on the 61.3 deg cell:
212 s and 6.1 GB for the whole command (its factorization alone: 166 s on one core, 4.5e8
nonzeros, 3.2e12 flops; estimated 2.9 min, 6.4 GB). SuperLU
(``solver = "superlu"``) on it: not finished after 60 min (20.6 CPU minutes) at 12.6 GB, and once
``gstrf was called with invalid arguments`` (its 32-bit indices); ``cell.SUPERLU_MAX_UNKNOWNS``
refuses such cells before this module is asked.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from typing import Callable, Mapping

from tentacle_sim.errors import InputError

__all__ = ["BUDGET_SECONDS", "BUDGET_BYTES", "MEMORY_ENV", "CostWarning", "CostEstimate",
           "estimate", "memory_limit", "check_cost"]

BUDGET_SECONDS = 120.0
"""Longest solve [s] started without a note: a design a user writes should homogenize at the
default mesh within about 2 minutes..."""

BUDGET_BYTES = 4 * 2**30
"""...and 4 GiB [bytes]."""

MEMORY_ENV = "TENTACLE_SIM_FE_MEMORY"
"""Environment variable overriding ``memory_limit`` [GiB] (e.g. a shared machine's share)."""

# --- fitted constants (see the module doc) ----------------------------------------------------
_BASE_BYTES = 0.35e9            # interpreter, numpy, scipy, skfem, the mesh
_BYTES_PER_ELEMENT = 150e3      # scalar basis, COO and CSR of the assembly, K, P^T K P, A
_BYTES_PER_ROW_RING_POINT = 7776.0  # a fibre row's ring operators (2 rings x 27 x 3 x 12 B, 4 copies)
_SECONDS_PER_ELEMENT = 1.0e-3   # assembly, periodic reduction, fibre coupling, system
_FILL_PER_LAYER_UNKNOWN = 310   # L + U entries of one layer's 2D factor per unknown of the layer
_SECONDS_PER_RHS_FILL = 1.26e-9  # capacitance: one right-hand side through one factor entry, 1 core
_PCG_ITERATIONS = 15            # measured 10-11 (up to 22 in single precision)
_SECONDS_PER_NNZ_ITERATION = 1.5e-8  # one CG iteration (4 columns) per matrix entry of A
_NNZ_PER_UNKNOWN = 240
_PARDISO_FILL = 453e6           # nnz(L) of the 61.3 deg cell (190,220 unknowns)
_PARDISO_SECONDS = 166.0        # its factorization and solve on one core
_REFERENCE_UNKNOWNS = 190_220


class CostWarning(UserWarning):
    """A homogenization that will take longer or more memory than ``BUDGET_*``."""


@dataclass(frozen=True)
class CostEstimate:
    """Estimated cost of one cell's solve.

    Attributes:
        solver: "pardiso", "layered" or "superlu".
        unknowns: Solid unknowns.
        fiber_rows: Fibre rows (1 per truss member, 6 per beam member).
        seconds: Wall time [s] on one core of the project's machine.
        bytes: Peak memory [bytes].
    """

    solver: str
    unknowns: int
    fiber_rows: int
    seconds: float
    bytes: float

    def describe(self) -> str:
        """``190,220 unknowns and 1,590 fibre rows: about 2.5 GB and 1.0 min with layered``."""
        t = self.seconds
        when = f"{t:.0f} s" if t < 90 else (f"{t / 60:.1f} min" if t < 5400 else f"{t / 3600:.3g} h")
        return (f"{self.unknowns:,} unknowns and {self.fiber_rows:,} fibre rows: about "
                f"{self.bytes / 1e9:.3g} GB and {when} with {self.solver}")


def _layer_unknowns(size) -> int:
    return 6 * ((2 * size.n_c + 1) ** 2 + 16 * size.n_c * size.n_r)


def _ring_points(design, size) -> int:
    """Points on each bond ring (``fe._ring_count``), from the element size in the fibres' normal
    plane (radial size and the size along the in-surface normal)."""
    from tentacle_sim.homogenization.cell import RING_POINTS
    from tentacle_sim.homogenization.mesh import INNER_FRACTION

    if not design.helices:
        return 0
    r = design.diameter / 2.0
    h_r = r * (1.0 - INNER_FRACTION) / size.n_r
    h_phi = 2 * math.pi * design.helix_radius / (4 * size.n_c)
    h_z = design.cell_length / max(size.n_z, 1)
    c, s = (0.0, 1.0) if design.is_rings else (math.cos(design.angle), math.sin(design.angle))
    h = math.sqrt(h_r / math.hypot(c / h_phi, s / h_z))
    return max(RING_POINTS, math.ceil(2 * math.pi * design.fiber_diameter / 2 / (h / 3)))


def estimate(design, size, solver: str) -> CostEstimate:
    """The cost of ``design``'s cell of counts ``size`` (``cell.cell_size``) with ``solver``."""
    n = float(size.unknowns)
    elements = float((size.n_c ** 2 + 4 * size.n_c * size.n_r) * size.n_z)
    rows = float(size.fiber_nodes) * (6 if design.fiber_model == "beam" else 1)
    base_bytes = (_BASE_BYTES + _BYTES_PER_ELEMENT * elements
                  + _BYTES_PER_ROW_RING_POINT * rows * _ring_points(design, size))
    base_seconds = _SECONDS_PER_ELEMENT * elements
    nnz = _NNZ_PER_UNKNOWN * n
    if solver == "layered":
        b = float(_layer_unknowns(size))
        waves = size.n_z // 2 + 1
        fill = _FILL_PER_LAYER_UNKNOWN * b
        workers = max(1, min(2, os.cpu_count() or 1))
        seconds = (base_seconds + _SECONDS_PER_RHS_FILL * rows * fill * waves / workers
                   + _PCG_ITERATIONS * _SECONDS_PER_NNZ_ITERATION * nnz)
        memory = (base_bytes + 16.0 * fill * waves                        # the layer factors
                  + workers * 2 * 16.0 * b * min(rows, 512)                 # right-hand sides
                  + 3 * 8.0 * rows * rows)                                  # the capacitance
    else:  # a direct Cholesky: fill ~ n^(4/3), work ~ n^(3/2) on these cells
        scale = n / _REFERENCE_UNKNOWNS
        factor = _PARDISO_FILL * scale ** (4.0 / 3.0)
        seconds = base_seconds + _PARDISO_SECONDS * scale ** 1.5
        if solver == "superlu":  # an LU (both factors) of a minimum-degree ordering
            factor, seconds = 3.0 * factor, 14.0 * seconds
        memory = base_bytes + 8.0 * factor + 24.0 * nnz
    return CostEstimate(solver, int(size.unknowns), int(rows), seconds, memory)


def memory_limit() -> float:
    """Memory a solve may use [bytes]: ``$TENTACLE_SIM_FE_MEMORY`` [GiB] where set, else 85 % of
    this machine's physical memory."""
    env = os.environ.get(MEMORY_ENV, "").strip()
    if env:
        try:
            value = float(env)
        except ValueError:
            raise InputError(f"${MEMORY_ENV}", MEMORY_ENV, "a memory size in GiB", env) from None
        if not math.isfinite(value) or value <= 0:
            raise InputError(f"${MEMORY_ENV}", MEMORY_ENV, "a memory size in GiB > 0", env)
        return value * 2**30
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):  # not POSIX: assume the project's machine
        total = 24 * 2**30
    return 0.85 * total


def _remedies(solver: str, memory: bool) -> str:
    """What would help: always a coarser mesh; for memory, the solver that needs least; for
    time, the faster one."""
    from tentacle_sim.homogenization.solver import PARDISO_REMEDY

    if solver == "layered":
        return "a coarser --mesh" if memory else (f"a coarser --mesh, or {PARDISO_REMEDY} "
                                                  "(PARDISO: faster on cells of many fibre rows)")
    return "a coarser --mesh, or --solver layered (a fraction of a direct solver's memory)"


def check_cost(design, size, solver: str, *, source: str = "homogenization",
               keys: Mapping[str, str] | None = None,
               notice: Callable[[str], None] | None = None) -> CostEstimate:
    """Refuse a cell that would not fit in memory; announce one beyond the budget.

    Args:
        design: The ``HelixDesign``.
        size: Its ``cell.cell_size`` at the mesh level asked for.
        solver: The concrete solver (``solver.choose``).
        source, keys: For the error (its key is ``keys["mesh"]``, default "mesh").
        notice: Called with one line where the estimate exceeds ``BUDGET_SECONDS`` or
            ``BUDGET_BYTES`` (default: a ``CostWarning``).

    Raises:
        InputError: the estimated peak memory exceeds ``memory_limit()``.
    """
    est = estimate(design, size, solver)
    limit = memory_limit()
    key = (keys or {}).get("mesh", "mesh")
    if est.bytes > limit:
        raise InputError(source, key, f"a cell that fits in {limit / 1e9:.3g} GB of memory "
                         f"(85 % of this machine's, or ${MEMORY_ENV}; {_remedies(solver, True)})",
                         f"<{est.describe()}>")
    if est.seconds > BUDGET_SECONDS or est.bytes > BUDGET_BYTES:
        line = (f"this homogenization needs {est.describe()} (more than "
                f"{BUDGET_SECONDS / 60:.0f} min or {BUDGET_BYTES / 2**30:.0f} GiB); "
                f"{_remedies(solver, est.bytes > BUDGET_BYTES and est.seconds <= BUDGET_SECONDS)}")
        if notice is None:
            warnings.warn(line, CostWarning, stacklevel=3)
        else:
            notice(line)
    return est
