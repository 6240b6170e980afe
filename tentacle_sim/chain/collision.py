"""Who touches whom: MuJoCo contact bits shared by the chain and the obstacles.

Two geoms collide when (contype_a & conaffinity_b) or (contype_b & conaffinity_a). The tentacle
touches obstacles and never itself (its links would collide at every joint).
"""

TENTACLE_CONTYPE, TENTACLE_CONAFFINITY = 1, 2
OBSTACLE_CONTYPE, OBSTACLE_CONAFFINITY = 2, 1
