"""The lumen part of `NavigationEnv`'s observation: clearance to the wall and whether it touches.

The same quantities, from the same functions, as the replay's ``lumen.clearance`` and
``lumen.in_contact`` metrics (`tentacle_sim.chain.metrics.FrameMetrics`), without the frame's
other metrics.
"""

from __future__ import annotations

import mujoco
import numpy as np

from tentacle_sim.anatomy.lumen import Lumen
from tentacle_sim.anatomy.wall import wall_contact_forces
from tentacle_sim.chain.builder import Chain
from tentacle_sim.chain.lumen_wall import IN_CONTACT_DISTANCE, WALL_NAME, BodySamples
from tentacle_sim.chain.metrics import centreline_at

__all__ = ["WallState"]


class WallState:
    """Clearance and contact of the exposed body with a lumen's wall.

    Args:
        chain: A chain built with the lumen's wall (`build_scenario_chain` of a scenario with a lumen).
        lumen: The lumen.
    """

    def __init__(self, chain: Chain, lumen: Lumen):
        self.chain = chain
        self.lumen = lumen
        self.samples = BodySamples(chain.design)
        model = chain.model
        self.wall_ids = np.array([i for i in range(model.ngeom) if model.geom(i).name.startswith(WALL_NAME)],
                                 dtype=int)

    def state(self, data: mujoco.MjData, exposed: float) -> tuple[float, float]:
        """(clearance [m], in contact 0.0 or 1.0) with `exposed` [m] out; kinematics must be current.

        Clearance: the smallest distance from the exposed body's surface to the wall (negative when
        it is pressed into the wall). In contact: a clearance below `IN_CONTACT_DISTANCE`, or any
        active wall contact.
        """
        s, chain = self.samples, self.chain
        out = s.exposed(exposed, chain.design.total_length)
        clearance = float(np.min(self.lumen.clearance(centreline_at(chain, data, s.arcs[out])) - s.radii[out]))
        _, _, forces = wall_contact_forces(chain.model, data, self.wall_ids)
        return clearance, float(clearance < IN_CONTACT_DISTANCE or forces.size > 0)
