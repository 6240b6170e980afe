"""Compiled C: the MuJoCo engine plugins (the m x B load, `magnetic_plugin.c`; the lumen's tube
distance, `tube_sdf.c`), the energy Hessian of the stability check (`energy_hessian.c`, a plain
library that `tentacle_sim.chain.native_hessian` calls through ctypes), and their build.

- `build`: finds, compiles (system C compiler, mujoco wheel headers) and loads the plugin library;
- `library`: the library's names and MuJoCo's plugin entry point.

What puts the m x B plugin in a chain, and writes the field as controls, is
`tentacle_sim.chain.native_wrench` (this folder sits below the chain and knows nothing of it).

The numpy `tentacle_sim.chain.wrench.MagneticWrench` stays the reference: both give the same steps
(tests/test_native.py).
"""
