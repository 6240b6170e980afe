"""What the test suite and the scripts share: reference problems with their answers, and the fuzzer.

Not used by the simulator; nothing in the rest of the package imports it.

* `tentacle_sim.testing.reference`: the reference problems (the paper's 20 mm tip-magnet
  cantilever, the hard-magnetic elastica) and their independent answers (closed forms, a
  ``solve_bvp`` solution). ``tests/test_core_physics.py`` asserts against them;
  ``scripts/studies/core_accuracy.py`` and ``scripts/benchmarks/bench_link_count.py`` print the
  chain's errors against the same numbers.
* `tentacle_sim.testing.fuzz`: the seeded input fuzzer of ``tests/test_fuzz.py`` and
  ``scripts/checks/fuzz_inputs.py`` (mutations of valid documents, one CLI run per case).
"""
