"""The SAPIEN grasp test: simulation success of grasps (the DexGraspNet benchmark's SR, in SAPIEN instead of Isaac Gym).

Each grasp is tested in SAPIEN 3 PhysX (CPU, no renderer):

* **Hand**: the hand's fixed-base ``sim.urdf`` (collision shapes only), loaded once per
  :class:`GraspSimulator`; its root link is teleported to the grasp's root pose and every link has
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
* **Sequence**: the hand is set to the grasp's joint values, the object to its world pose; the
  drives then settle the squeeze for ``settle_time_s`` = 0.3 s without any external force. That
  settled state (joint positions, object pose, zero velocities) is the start of each of the six
  trials: for each direction d in +x, -x, +y, -y, +z, -z (world axes), a constant acceleration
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

import numpy as np
import sapien
import torch

from dexdata.hands.folders import SIM_URDF, load_model_dir
from dexdata.hands.kinematics import HandKinematics
from dexdata.physics.params import SimParams, SimTestParams
from dexdata.physics.sapien.scene import add_convex_object, make_scene, pose_from_matrix
from dexdata.physics.tasks import squeeze_targets
from dexdata.physics.types import GRAVITY_DIRECTIONS, SimTestResult


class GraspSimulator:
    """One SAPIEN scene holding one hand, reused for every grasp of that hand.

    Grasps run one after another in that scene (teleporting the hand and object), so a label can
    depend on the grasps before it (PhysX keeps contact state a teleport does not clear; to be
    fixed by issue #13). Kept as it is so that outputs do not change.

    Args:
        model_dir: the hand's ``hand_model`` step folder (``sim.urdf``, ``model.json``).
        params: test constants. sim: simulator parameters (timestep, solver iterations).
    """

    def __init__(self, model_dir: str | Path, params: SimTestParams | None = None, sim: SimParams | None = None):
        self.params = params or SimTestParams()
        self.sim = sim or SimParams()
        self.spec, self.model, _ = load_model_dir(model_dir)
        self.kin = HandKinematics(self.model, dtype=torch.float64)
        self.scene = make_scene(self.sim)
        self.material = sapien.physx.PhysxMaterial(self.params.friction, self.params.friction, 0.0)
        loader = self.scene.create_urdf_loader()
        loader.fix_root_link = True
        loader.set_material(self.params.friction, self.params.friction, 0.0)
        urdf = Path(model_dir) / SIM_URDF
        if not urdf.is_file():
            raise FileNotFoundError(f"{urdf}: the hand's simulation URDF is missing (build the hand assets first)")
        self.robot = loader.load(str(urdf))
        for link in self.robot.links:
            link.disable_gravity = True
        self.joints = list(self.robot.active_joints)
        names = [j.name for j in self.joints]
        col = {n: i for i, n in enumerate(self.kin.joint_names)}
        missing = [n for n in names if n not in col]
        if missing:
            raise ValueError(f"hand {self.spec.name!r}: sim.urdf joints {missing} are not movable joints of the model")
        self._sapien_to_full = np.array([col[n] for n in names], dtype=np.int64)
        for j in self.joints:
            j.set_drive_property(self.params.stiffness, self.params.damping, force_limit=self.params.force_limit)
        self.object: sapien.physx.PhysxRigidDynamicComponent | None = None
        self.object_key = None

    # -- object ---------------------------------------------------------------------------------
    def set_object(self, parts_obj_m: list[np.ndarray], key=None) -> None:
        """Replace the object by one made of these convex parts (object frame, metres).

        ``key`` (e.g. (object_id, scale)) lets repeated calls with the same object skip the rebuild.
        """
        if key is not None and key == self.object_key and self.object is not None:
            return
        if self.object is not None:
            self.scene.remove_entity(self.object.entity)
            self.object = None
        if not parts_obj_m:
            raise ValueError(f"object {key!r}: no convex parts")
        self.object = add_convex_object(self.scene, parts_obj_m, self.material, self.params.object_mass_kg,
                                        sapien.Pose(p=[0.0, 0.0, 10.0]), name="object")
        self.object.disable_gravity = True
        self.object_key = key

    def _com_world(self) -> np.ndarray:
        pose = self.object.entity_pose * self.object.cmass_local_pose
        return np.asarray(pose.p, dtype=np.float64)

    def _set_state(self, qpos: np.ndarray, obj_pose: sapien.Pose) -> None:
        self.robot.set_qpos(qpos.astype(np.float32))
        self.robot.set_qvel(np.zeros(len(qpos), np.float32))
        self.object.entity_pose = obj_pose
        self.object.linear_velocity = np.zeros(3, np.float32)
        self.object.angular_velocity = np.zeros(3, np.float32)

    # -- test -----------------------------------------------------------------------------------
    def test(self, root_world: np.ndarray, q_actuated: np.ndarray, object_world: np.ndarray) -> SimTestResult:
        """Run the six-direction test of one grasp.

        Args:
            root_world: (4, 4) pose of the hand's root link in the world [m].
            q_actuated: (A,) actuated joint values in ``kin.actuated_names`` order [rad or m].
            object_world: (4, 4) pose of the object frame in the world [m].
        """
        if self.object is None:
            raise RuntimeError("set_object() first")
        t0 = time.perf_counter()
        p = self.params
        q_actuated = np.asarray(q_actuated, np.float64).reshape(-1)
        if q_actuated.shape[0] != self.kin.num_actuated:
            raise ValueError(f"hand {self.spec.name!r}: expected {self.kin.num_actuated} joint values, "
                             f"got {q_actuated.shape[0]}")
        full_q = self.kin.full_joint_values(torch.as_tensor(q_actuated[None]))[0].numpy()
        full_t = self.kin.full_joint_values(torch.as_tensor(squeeze_targets(self.kin, q_actuated, p)[None]))[0].numpy()
        qpos0 = full_q[self._sapien_to_full]
        targets = full_t[self._sapien_to_full]
        self.robot.set_root_pose(pose_from_matrix(np.asarray(root_world, np.float64)))
        for j, t in zip(self.joints, targets):
            j.set_drive_target(float(t))
        obj_pose0 = pose_from_matrix(np.asarray(object_world, np.float64))
        self._set_state(qpos0, obj_pose0)
        com0 = self._com_world()
        for _ in range(int(round(p.settle_time_s / self.sim.timestep_s))):
            self.scene.step()
        qpos_s = np.asarray(self.robot.get_qpos(), np.float64)
        obj_pose_s = self.object.entity_pose
        settle = float(np.linalg.norm(self._com_world() - com0))
        n_test = int(round(p.test_time_s / self.sim.timestep_s))
        holds = np.zeros(6, dtype=bool)
        travel = np.zeros(6, dtype=np.float64)
        zero = np.zeros(3, np.float32)
        for k, d in enumerate(GRAVITY_DIRECTIONS):
            self._set_state(qpos_s, obj_pose_s)
            acc = (p.acceleration_m_s2 * d).astype(np.float32)
            for _ in range(n_test):
                self.object.add_force_torque(acc, zero, mode="acceleration")
                self.scene.step()
            com = self._com_world()
            dist = float(np.linalg.norm(com - com0)) if np.all(np.isfinite(com)) else float("inf")
            travel[k] = dist
            holds[k] = dist < p.max_translation_m
        return SimTestResult(holds=holds, translation_m=travel, settle_translation_m=settle,
                             seconds=time.perf_counter() - t0)
