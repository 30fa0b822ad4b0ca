"""The iterative data engine (paper section 3, "iterative data generation"), one round at a time.

Round 0 is the seed: the lift demonstrations of the seed stage that the simulator accepted. Round r
trains DexSimple on round r-1's dataset, samples pi x |round r-1| key poses under debiased
conditions (:mod:`dexdata.debias`), post-optimises them with E_post (no force-closure term),
plans their trajectories (:mod:`dexdata.motion`), filters them in SAPIEN (:mod:`dexdata.sim`) and
adds the successes, rebalanced, to the dataset. See docs/generate.md.

- :mod:`dexdata.generate.schema`: the demonstration (round dataset) table.
- :mod:`dexdata.generate.postopt`: E_post optimisation of sampled key poses.
- :mod:`dexdata.generate.stage`: one function per rule (seed dataset, train, propose, merge, summary).
"""
