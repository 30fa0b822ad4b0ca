"""The simulate stage: labels of lift and articulation trajectories (:mod:`dexdata.sim.stage`) and
their result tables (:mod:`dexdata.sim.schema`); the physics itself is :mod:`dexdata.physics`."""
