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


def skip_collision_detection(model) -> bool:
    """Switch MuJoCo's collision detection off (``mjDSBL_CONTACT``) in a `model` that `cannot_collide`,
    and say whether it was. Such a model finds no contact anyway; the broad phase over its capsules
    is about a tenth of a Fig. 7 step (1.7 of 19 us measured here), and every result stays the same
    bits (`tests/test_collision_skip.py`)."""
    import mujoco

    if not cannot_collide(model):
        return False
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    return True
