"""The SAPIEN grasp test: simulation success of grasps (the DexGraspNet benchmark's SR, in SAPIEN instead of Isaac Gym).

Each grasp is tested in SAPIEN 3 PhysX (CPU, no renderer):

* **Hand**: the hand's fixed-base ``sim.urdf`` (collision shapes only), parsed once per process
  and built into a fresh scene for every trial; its root link is teleported to the grasp's root pose and every link has
  gravity disabled (as DexGraspNet's ``disable_gravity`` hand asset). Every movable joint of the
  URDF (actuated and mimic) gets a PD position drive; mimic joints are driven in software: their
  targets are :meth:`HandKinematics.full_joint_values` of the squeezed actuated targets.
* **Squeeze**: targets = grasp joint values moved by ``squeeze_rad`` (revolute) / ``squeeze_m``
  (prismatic) along the hand's closing direction (:func:`dexdata.hands.derived.closing_direction`,
  which leaves symmetric-range joints such as abduction at their grasp value), clipped into the
  joint limits. With stiffness ``K`` a blocked joint presses with ``K * squeeze`` (default
  5 N m/rad * 0.1 rad = 0.5 N m, i.e. ~5-10 N at a fingertip 5-10 cm from the joint, several times
  what a 0.1 kg object needs at friction 1). This replaces DexGraspNet's targets that move the
  contact points 1 cm (in the original: 5 mm) further along the inward normal, which need object
  distance queries and IK; the joint-space squeeze is hand-agnostic and needs neither.
* **Object**: a free rigid body of its CoACD convex parts (metres), mass ``object_mass_kg`` =
  0.1 kg (the Dex1B simulator table), inertia of the uniform-density shape rescaled to that mass,
  gravity disabled, no table. Static = dynamic friction ``friction`` = 1.0 on hand and object
  (restitution 0). DexGraspNet's Isaac validator uses friction 3 on both; UniDexGrasp/UGG's Q1 uses
  mu = 1; 1.0 is a rubber-on-plastic value and stays below DexGraspNet's generous 3.
* **Sequence**: in a new scene the hand is set to the grasp's joint values, the object to its
  world pose; the drives then settle the squeeze for ``settle_time_s`` = 0.3 s without any external force. That
  settled state (joint positions, object pose, zero velocities) is the start of each of the six
  trials, each in a new scene of its own (so a label depends on its grasp only, issue #13): for each direction d in +x, -x, +y, -y, +z, -z (world axes), a constant acceleration
  ``acceleration_m_s2 * d`` = 9.8 m/s^2 (gravity) acts on the object's centre of mass for
  ``test_time_s`` = 1.0 s (DexGraspNet: 100 steps at 60 Hz = 1.67 s; an object that slips falls
  4.9 m in 1 s, far past the threshold). Rotating gravity in the world is equivalent to
  DexGraspNet's rotation of the whole environment.
* **Verdict**: a direction holds when the object's centre of mass ends less than
  ``max_translation_m`` = 2 cm from where it was in the grasp (before the settle) and the state
  is finite. ``success_all6``: all six hold (DexGraspNet); ``success_any``: at least one holds
  (the Dex1B appendix). The reported SR also requires max penetration < 5 mm (see
  :mod:`dexdata.metrics.grasps`).

Timing: simulator steps are ``SimParams.timestep_s`` (default 0.01 s, 100 Hz, 30 position
iterations, contact offset 1 mm: the Dex1B table), so a grasp costs
(0.3 + 6 * 1.0) / 0.01 = 630 steps.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Sequence

import numpy as np
import sapien
import torch

from dexdata.hands.folders import SIM_URDF, load_model_dir
from dexdata.hands.kinematics import HandKinematics
from dexdata.physics.params import SimParams, SimTestParams
from dexdata.physics.sapien.scene import add_convex_object, build_urdf, make_scene, pose_from_matrix
from dexdata.physics.tasks import grasp_test_joints
from dexdata.physics.types import GRAVITY_DIRECTIONS, SimTestResult


class GraspSimulator:
    """The six-direction test of one hand's grasps, every trial in a fresh SAPIEN scene.

    A grasp's label depends on that grasp alone (issue #13): the settle runs in a new scene (hand,
    object), and each of the six directions runs in another new scene started from the settled
    state (joint positions, object pose, zero velocities), so nothing PhysX carries between steps
    (contact pairs and their order, solver warm starts, sleeping) passes from one grasp, or one
    direction, to the next. A grasp gives the same result alone, in any batch, in any order and in
    any shard. The hand's URDF is parsed once per process and file version
    (:func:`~dexdata.physics.sapien.scene.build_urdf`); a scene costs about 1 ms.

    Args:
        model_dir: the hand's ``hand_model`` step folder (``sim.urdf``, ``model.json``).
        params: test constants. sim: simulator parameters (timestep, solver iterations).
    """

    def __init__(self, model_dir: str | Path, params: SimTestParams | None = None, sim: SimParams | None = None):
        self.params = params or SimTestParams()
        self.sim = sim or SimParams()
        self.urdf = Path(model_dir) / SIM_URDF
        if not self.urdf.is_file():
            raise FileNotFoundError(f"{self.urdf}: the hand's simulation URDF is missing (build the hand assets first)")
        self.spec, self.model, _ = load_model_dir(model_dir)
        self.kin = HandKinematics(self.model, dtype=torch.float64)
        friction = float(self.params.friction)
        self._material = (friction, friction, 0.0)
        scene = make_scene(self.sim)
        robot = self._load_hand(scene)
        names = [j.name for j in robot.active_joints]
        col = {n: i for i, n in enumerate(self.kin.joint_names)}
        missing = [n for n in names if n not in col]
        if missing:
            raise ValueError(f"hand {self.spec.name!r}: sim.urdf joints {missing} are not movable joints of the model")
        self._sapien_to_full = np.array([col[n] for n in names], dtype=np.int64)

    # -- one trial's world ------------------------------------------------------------------------
    def _load_hand(self, scene: sapien.Scene) -> sapien.physx.PhysxArticulation:
        robot = build_urdf(scene, self.urdf, True, self._material)
        if robot is None:
            raise ValueError(f"{self.urdf}: SAPIEN could not load the URDF")
        for link in robot.links:
            link.disable_gravity = True
        for j in robot.active_joints:
            j.set_drive_property(self.params.stiffness, self.params.damping, force_limit=self.params.force_limit)
        return robot

    def _world(self, root_world: np.ndarray, targets: np.ndarray, qpos: np.ndarray,
               parts_obj_m: Sequence[np.ndarray], obj_pose: sapien.Pose):
        """A new scene: the hand at ``root_world`` with joint positions ``qpos`` driven towards
        ``targets``, the object (gravity off) at ``obj_pose``, everything at rest."""
        scene = make_scene(self.sim)
        robot = self._load_hand(scene)
        robot.set_root_pose(pose_from_matrix(root_world))
        for j, t in zip(robot.active_joints, targets):
            j.set_drive_target(float(t))
        robot.set_qpos(qpos.astype(np.float32))
        robot.set_qvel(np.zeros(len(qpos), np.float32))
        material = sapien.physx.PhysxMaterial(*self._material)
        body = add_convex_object(scene, [np.asarray(v, np.float64) for v in parts_obj_m], material,
                                 self.params.object_mass_kg, obj_pose, name="object")
        body.disable_gravity = True
        return scene, robot, body

    @staticmethod
    def _com_world(body) -> np.ndarray:
        pose = body.entity_pose * body.cmass_local_pose
        return np.asarray(pose.p, dtype=np.float64)

    # -- test -----------------------------------------------------------------------------------
    def test(self, root_world: np.ndarray, q_actuated: np.ndarray, object_world: np.ndarray,
             parts_obj_m: Sequence[np.ndarray]) -> SimTestResult:
        """Run the six-direction test of one grasp.

        Args:
            root_world: (4, 4) pose of the hand's root link in the world [m].
            q_actuated: (A,) actuated joint values in ``kin.actuated_names`` order [rad or m].
            object_world: (4, 4) pose of the object frame in the world [m].
            parts_obj_m: the object's convex parts, (V, 3) vertices each in the object frame [m].
        """
        t0 = time.perf_counter()
        p = self.params
        full_q, full_t = grasp_test_joints(self.kin, self.spec.name, q_actuated, p, parts_obj_m)
        root_world = np.asarray(root_world, np.float64)
        qpos0 = full_q[self._sapien_to_full]
        targets = full_t[self._sapien_to_full]
        scene, robot, body = self._world(root_world, targets, qpos0, parts_obj_m,
                                         pose_from_matrix(np.asarray(object_world, np.float64)))
        com0 = self._com_world(body)
        for _ in range(int(round(p.settle_time_s / self.sim.timestep_s))):
            scene.step()
        qpos_s = np.asarray(robot.get_qpos(), np.float64)
        obj_pose_s = body.entity_pose
        settle = float(np.linalg.norm(self._com_world(body) - com0))
        n_test = int(round(p.test_time_s / self.sim.timestep_s))
        holds = np.zeros(6, dtype=bool)
        travel = np.zeros(6, dtype=np.float64)
        zero = np.zeros(3, np.float32)
        for k, d in enumerate(GRAVITY_DIRECTIONS):
            scene, robot, body = self._world(root_world, targets, qpos_s, parts_obj_m, obj_pose_s)
            acc = (p.acceleration_m_s2 * d).astype(np.float32)
            for _ in range(n_test):
                body.add_force_torque(acc, zero, mode="acceleration")
                scene.step()
            com = self._com_world(body)
            dist = float(np.linalg.norm(com - com0)) if np.all(np.isfinite(com)) else float("inf")
            travel[k] = dist
            holds[k] = dist < p.max_translation_m
        return SimTestResult(holds=holds, translation_m=travel, settle_translation_m=settle,
                             seconds=time.perf_counter() - t0)
