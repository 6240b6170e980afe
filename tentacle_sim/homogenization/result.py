"""The result of a homogenization: ``HomogenizationResult`` (section stiffness, mesh, timing,
inputs, provenance), as returned and as stored in the cache (``to_dict`` / ``from_dict``)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Mapping

__all__ = ["HomogenizationResult"]


@dataclass(frozen=True)
class HomogenizationResult:
    """Homogenized section stiffness of a helix-reinforced elastomer rod.

    Attributes:
        EI1: Bending stiffness about the section's x axis (d1) [N m^2].
        EI2: Bending stiffness about the section's y axis (d2) [N m^2].
        GJ: Torsional stiffness [N m^2].
        EA: Axial stiffness [N].
        EI0: Unreinforced E*pi*r^4/4 (closed form) [N m^2].
        GJ0: Unreinforced mu*pi*r^4/2 (closed form) [N m^2].
        EA0: Unreinforced E*pi*r^2 (closed form) [N].
        stiffness_matrix: 4x4 K [N, N m, N m^2] for (axial strain, curvature x, curvature y,
            twist rate); the values above are its diagonal (kinematic loading, other strains 0).
        compliant: EA, EI1, EI2, GJ from 1/diag(K^-1) (the other generalized forces zero).
        mesh: Mesh description (level, divisions, cell length, element/dof counts).
        convergence: Discretization notes (e.g. closed-form check of the solid on this mesh).
        runtime_s: Wall time of the solve [s] (0 for a cache hit's lookup itself, see
            ``lookup_s``).
        inputs: The validated inputs (``HelixDesign.to_dict()``).
        provenance: Method, method version, package and scikit-fem versions.
        from_cache: True when read from the cache.
        lookup_s: Cache lookup time [s].
    """

    EI1: float
    EI2: float
    GJ: float
    EA: float
    EI0: float
    GJ0: float
    EA0: float
    stiffness_matrix: tuple
    compliant: dict
    mesh: dict
    convergence: dict
    runtime_s: float
    inputs: dict
    provenance: dict
    from_cache: bool = False
    lookup_s: float = 0.0

    @property
    def EI(self) -> float:
        """Mean bending stiffness (EI1 + EI2)/2 [N m^2]."""
        return 0.5 * (self.EI1 + self.EI2)

    @property
    def bending_ratio(self) -> float:
        """EI / EI0 [-]."""
        return self.EI / self.EI0

    @property
    def twist_ratio(self) -> float:
        """GJ / GJ0 [-]."""
        return self.GJ / self.GJ0

    def to_dict(self) -> dict:
        d = asdict(self)
        d["EI"] = self.EI
        d["EI_ratio"] = self.bending_ratio
        d["GJ_ratio"] = self.twist_ratio
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> "HomogenizationResult":
        names = cls.__dataclass_fields__.keys()
        kw = {k: d[k] for k in names if k in d}
        kw["stiffness_matrix"] = tuple(tuple(float(v) for v in row) for row in kw["stiffness_matrix"])
        return cls(**kw)
