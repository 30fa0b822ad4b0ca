"""The SAPIEN 3 PhysX CPU backend (the only package of dexdata that imports ``sapien``).

* :mod:`~dexdata.physics.sapien.scene`: scenes, table, convex bodies, the parsed-URDF cache;
* :mod:`~dexdata.physics.sapien.rollout`: :class:`TrajectorySimulator`, the lift and articulation
  rollout core;
* :mod:`~dexdata.physics.sapien.episode`: :class:`SteppedRollout`, a rollout one control frame at
  a time (the benchmark environments);
* :mod:`~dexdata.physics.sapien.grasp_test`: :class:`GraspSimulator`, the 6-direction grasp test;
* :mod:`~dexdata.physics.sapien.stable`: :func:`settle`, one stable-pose candidate;
* :mod:`~dexdata.physics.sapien.articulated`: :func:`load_articulated`, an articulated folder in a scene;
* :mod:`~dexdata.physics.sapien.backend`: :class:`SapienBackend`, registered as ``"sapien"``.
"""

from dexdata.physics.sapien.backend import SapienBackend
from dexdata.physics.sapien.grasp_test import GraspSimulator
from dexdata.physics.sapien.rollout import TrajectorySimulator, rollout_articulation, rollout_lift

__all__ = ["GraspSimulator", "SapienBackend", "TrajectorySimulator", "rollout_articulation", "rollout_lift"]
