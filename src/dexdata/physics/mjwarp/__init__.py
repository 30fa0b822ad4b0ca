"""The MuJoCo Warp physics backend: :class:`MjwarpBackend`, registered as ``"mjwarp"``.

The mujoco backend's model (:mod:`dexdata.physics.mujoco.model`) in N worlds of one MuJoCo Warp
model per call, on a GPU when warp sees one (else warp's CPU device):
:mod:`~dexdata.physics.mjwarp.worlds` (objects of any part count in fixed mesh slots, per-world
model fields), :mod:`~dexdata.physics.mjwarp.kernels` (the per-step reductions on the device),
:mod:`~dexdata.physics.mjwarp.lift` (lift rollouts), :mod:`~dexdata.physics.mjwarp.articulated`
(articulation rollouts, one model per articulated object version), :mod:`~dexdata.physics.mjwarp.grasp`
(the 6-direction grasp test) and :mod:`~dexdata.physics.mjwarp.backend`. Importing it imports warp and
mujoco_warp. Docs: docs/simulate.md, "The mjwarp backend".
"""

from dexdata.physics.mjwarp.backend import MjwarpBackend

__all__ = ["MjwarpBackend"]
