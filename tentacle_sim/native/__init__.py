"""The m x B load as a native MuJoCo engine plugin (C), and what drives it.

- `build`: finds, compiles (system C compiler, mujoco wheel headers) and loads the plugin library;
- `plugin`: the spec edit that puts it in a chain, and the field written as controls.

The numpy `tentacle_sim.chain.wrench.MagneticWrench` stays the reference: both give the same steps
(tests/test_native.py).
"""
