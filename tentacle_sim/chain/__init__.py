"""The tentacle as a MuJoCo model and what acts on it.

- `builder`: design -> MjSpec chain of capsule links with elastic hinges -> `Chain`;
- `collision`: contact bits shared by the chain, obstacles and lumen walls;
- `obstacles`, `insertion`: static obstacles and the introducer (carriage and hinge release);
- `magnet_points`, `wrench`: where the magnetic material sits, and the m x B force callback;
- `energy`: the chain's potential energy with its exact gradient and Hessian;
- `simulator`: stepping; `metrics`: what is recorded per frame.

Above `design/` and `magnetics/`; below `statics/`, `scenario/` and `runs/`.
"""
