"""The MuJoCo (C, CPU) physics backend: :class:`MujocoBackend`, registered as ``"mujoco"``.

The only package of dexdata besides :mod:`dexdata.physics.mjwarp` that imports ``mujoco``:
:mod:`~dexdata.physics.mujoco.model` (the model builder: hand URDF, convex object, table,
contact and drive parameters), :mod:`~dexdata.physics.mujoco.params` (:class:`MujocoParams`, the
contact and stepping constants), :mod:`~dexdata.physics.mujoco.rollout` (:class:`MujocoRollout`,
the lift rollout core), :mod:`~dexdata.physics.mujoco.trials` (the grasp test and the settle)
and :mod:`~dexdata.physics.mujoco.backend`. Docs: docs/simulate.md, "The mujoco backend".
"""

from dexdata.physics.mujoco.backend import MujocoBackend
from dexdata.physics.mujoco.params import MujocoParams
from dexdata.physics.mujoco.rollout import MujocoRollout

__all__ = ["MujocoBackend", "MujocoParams", "MujocoRollout"]
