"""Who touches whom: MuJoCo contact bits shared by the chain and the obstacles.

Two geoms collide when (contype_a & conaffinity_b) or (contype_b & conaffinity_a). The tentacle
touches obstacles and never itself (its links would collide at every joint).
"""

TENTACLE_CONTYPE, TENTACLE_CONAFFINITY = 1, 2
OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY = 2, 1


def cannot_collide(model) -> bool:
    """Whether no two geoms of `model` (a ``mujoco.MjModel``) can ever make a contact: no explicit
    pair and no two geoms whose bits match (the introducer only clears bits, so a model that
    cannot collide when built never does)."""
    import numpy as np

    if model.npair:
        return False
    contype, conaffinity = model.geom_contype, model.geom_conaffinity
    if not contype.any() or not conaffinity.any():
        return True
    match = (contype[:, None] & conaffinity[None, :]) != 0
    np.fill_diagonal(match, False)  # a geom never collides with itself
    return not match.any()
