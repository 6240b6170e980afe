"""Compiled MuJoCo engine plugins: the m x B load (C, `magnetic_plugin.c`) and their build.

- `build`: finds, compiles (system C compiler, mujoco wheel headers) and loads the plugin library;
- `library`: the library's names and MuJoCo's plugin entry point.

What puts the m x B plugin in a chain, and writes the field as controls, is
`tentacle_sim.chain.native_wrench` (this folder sits below the chain and knows nothing of it).

The numpy `tentacle_sim.chain.wrench.MagneticWrench` stays the reference: both give the same steps
(tests/test_native.py).
"""
