"""Small-deflection estimate of the shipped EPM scenario's pull (models/scenarios/epm_pull_and_steer.toml).

    python scripts/studies/epm_estimate.py

An external magnet m_E x sits on the x axis through the tentacle's tip magnet (m_t x, at rest
at distance d0 from it). On that axis B = 2 k m_E / d^3 x and dB_x/dx = -6 k m_E / d^4 (k = mu0/4pi),
so the tip magnet feels F = 6 k m_E m_t / d^4 towards the external magnet and, once it tilts by
theta, the restoring couple -m_t B sin(theta). A linear cantilever (elastic length L, the
magnet's centre c beyond its end, EI of the small-strain modulus) carries both; the gap shrinks
by the deflection, so the two are solved together by fixed-point iteration. This is independent of
the simulator (beam theory and the textbook dipole field) and sets the scenario's expectations:
the estimate +- 5 %. Small-deflection theory leaves out the magnet's rise and the turn of the
force with the tilt (~theta^2, 1-2 % at the 5 deg here); the scenario runs without gravity, whose
axial pull stiffens the hanging tentacle by several per cent and is not in the estimate.
"""

from __future__ import annotations

import argparse
import math

from tentacle_sim.materials import ELASTOMERS, section_bending_stiffness

K = 1e-7  # mu0 / (4 pi) [T m/A]
M_TIP = 1.455 / (4e-7 * math.pi) * math.pi * 3.2e-3**2 / 4 * 3.2e-3  # N52 3.2 mm cylinder [A m^2]
M_EPM = 0.5  # external magnet [A m^2] (an 8 mm N52 cube)
D0 = 0.040  # rest gap between the magnet centres [m]
L_ELASTIC = 0.018 - 1.6e-3  # clamp to the magnet's proximal face [m]
C = 1.6e-3  # the magnet's centre beyond it [m]
TIP_BEYOND = 0.020 - 0.018  # the tip site beyond the magnet centre [m]


def estimate(ei: float) -> tuple[float, float, float]:
    """(deflection of the magnet centre [m], tilt [rad], tip deflection [m])."""
    delta = theta = 0.0
    for _ in range(200):
        d = D0 - delta
        force = 6 * K * M_EPM * M_TIP / d**4
        couple = -M_TIP * 2 * K * M_EPM / d**3 * math.sin(theta) + force * C  # about the elastic end
        theta_end = force * L_ELASTIC**2 / (2 * ei) + couple * L_ELASTIC / ei
        delta_end = force * L_ELASTIC**3 / (3 * ei) + couple * L_ELASTIC**2 / (2 * ei)
        delta, theta = delta_end + C * theta_end, theta_end
    return delta, theta, delta + TIP_BEYOND * math.sin(theta)


def main() -> None:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args()
    ecoflex = ELASTOMERS["ecoflex-00-30"]
    ei = section_bending_stiffness(ecoflex.youngs_modulus, 0.006)
    delta, theta, tip = estimate(ei)
    print(f"EI = {ei:.4e} N m^2; magnet centre moves {delta * 1e3:.3f} mm towards the EPM, tilts "
          f"{math.degrees(theta):.2f} deg; tip x = {tip * 1e3:.3f} mm")
    print(f"expectations (+-5 %): tip.x in [{0.95 * tip:.6f}, {1.05 * tip:.6f}] m, "
          f"magnet_1.bend_deg in [{0.95 * math.degrees(theta):.3f}, {1.05 * math.degrees(theta):.3f}]")


if __name__ == "__main__":
    main()
