"""The Dex1B benchmark's policies, trained on a release and evaluated closed-loop (docs/benchmark.md).

- :mod:`dexdata.policy.data`: the observation table (a release replayed in :mod:`dexdata.envs`) ->
  training steps (centred cloud, joint state, chunks of the next H actions), subsets, normaliser.
- :mod:`dexdata.policy.nets`: BC w. PointNet and DexSimple as a policy (dexdata.model's PointNet and CVAE).
- :mod:`dexdata.policy.ensemble`: ACT's temporal ensembling of the chunks.
- :mod:`dexdata.policy.train`: training, checkpoints with provenance, training curves.
- :mod:`dexdata.policy.rollout`: closed-loop episodes in the benchmark environments (``benchmark.backend``).
- :mod:`dexdata.policy.batched`: a split's episodes as one batch on the MuJoCo engines (mujoco, mjwarp).
- :mod:`dexdata.policy.report`: results table, Markdown, data-scaling figure.
- :mod:`dexdata.policy.stage`: the steps the rules of ``rules/benchmark.smk`` call.
"""
