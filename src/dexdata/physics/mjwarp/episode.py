"""N closed-loop lift episodes as N worlds of one MuJoCo Warp model, stepped one control frame at a
time: :class:`MjwarpEpisodeBatch` (what the benchmark's batched evaluation steps with ``--backend
mjwarp``, :mod:`dexdata.policy.batched`).

The filter's lift worlds (:class:`~dexdata.physics.mjwarp.lift.LiftWorlds`) get a whole target
array up front; here the targets of frame t arrive only after the policy has seen frame t - 1's
state, for every world at once. The worlds are the lift call's: the same slot model (one model,
each world's object in the object body's mesh slots, its base pose batched), the same start
(``start_worlds``: the object at its start pose, the hand at the first frame, forwarded), the same
per-step launches on the device (``check_state``, ``reduce_contacts``, ``check_start``, the step
clock) and per-frame checks (``end_frame``: speed limit, key frame, the world's last frame =
its episode's horizon), and the same observation (``LiftWorlds._observation``), so the verdict is
the filter's rule on the world. Per frame, only the frame's targets go to the device (N x J) and
the hands' joints, the objects' poses and the hand links' frames come back (N x nq, N x 7,
N x L x 12: ``xpos`` / ``xmat`` of the link bodies, the link frames of the hand model's collision
meshes), for the policy and the camera (the hand occludes the object's cloud).

A world stops (its observation frozen, as in the lift call) at its horizon, a start penetration or
an instability; it keeps stepping with the others. Lift only: an articulated object has its own
kinematic tree, one model per object version (:mod:`~dexdata.physics.mjwarp.articulated`), not
built here (ValueError naming the episode).
"""

from __future__ import annotations

import time
import warnings
from typing import Sequence

import numpy as np
import warp as wp

from dexdata.kernels_setup import init_warp
from dexdata.physics.mjwarp import kernels as K
from dexdata.physics.mjwarp.backend import DEFAULT_OBJECT_SLOTS, default_device
from dexdata.physics.mjwarp.lift import Buffers, LiftWorlds, WorldState, clear_autoreset, start_worlds
from dexdata.physics.mjwarp.worlds import distinct_objects, slot_model
from dexdata.physics.mujoco import model as mjm
from dexdata.physics.mujoco.episode import hand_link_bodies
from dexdata.physics.mujoco.rollout import MujocoRollout
from dexdata.physics.types import ROOT_DOF, LiftItem, RolloutObservation, SimObject


@wp.kernel
def set_ctrl_now(targets: wp.array2d(dtype=float), act: wp.array(dtype=int), ctrl: wp.array2d(dtype=float)):
    """ctrl[w, act[j]] = targets[w, j] (this frame's joint targets, model joint order)."""
    w, j = wp.tid()
    ctrl[w, act[j]] = targets[w, j]


class MjwarpEpisodeBatch:
    """N lift episodes as the worlds of one MuJoCo Warp call, stepped frame by frame.

    Args:
        sim: the hand's MuJoCo rollout core (the mujoco backend's; same model builder and params).
        objects: per episode, a rigid :class:`SimObject` at its start pose.
        first_frames: (N, 6 + A) the initial drive targets; ``base_poses_world``: N (4, 4).
        key_frames: per episode, the key frame (or None); ``horizon_steps``: per episode, its frames.
        device: a warp device (None: "cuda" when warp sees one, else "cpu").
        slots: object mesh slots per world; batch: the batched fields' leading dimension (>= N;
            None: N); buffers: contact and constraint buffers per world.
    """

    def __init__(self, sim: MujocoRollout, objects: Sequence[SimObject], first_frames, base_poses_world,
                 key_frames, horizon_steps, device: str | None = None, slots: int = DEFAULT_OBJECT_SLOTS,
                 batch: int | None = None, buffers: Buffers | None = None, kernel_cache=None):
        import mujoco_warp as mjw  # the engine, imported when a batch is made (as LiftWorlds.run does)

        n = len(objects)
        if not (len(first_frames) == len(base_poses_world) == len(key_frames) == len(horizon_steps) == n) or n < 1:
            raise ValueError(f"MjwarpEpisodeBatch: {n} objects, {len(first_frames)} first frames, "
                             f"{len(base_poses_world)} base poses, {len(key_frames)} key frames and "
                             f"{len(horizon_steps)} horizons (one each per episode, at least one)")
        for i, o in enumerate(objects):
            if not isinstance(o, SimObject):
                raise ValueError(f"episode {i}: the mjwarp backend evaluates lift episodes only (a rigid SimObject), "
                                 f"got {type(o).__name__}; evaluate articulation with --backend mujoco or sapien")
        init_warp(kernel_cache)
        self._t0 = time.perf_counter()
        self.mjw, self.sim = mjw, sim
        self.device = device or default_device()
        self.buffers = buffers or Buffers(96, 512)
        self.horizon_steps = np.asarray(horizon_steps, np.int64)
        key = [None if k is None else int(k) for k in key_frames]
        items = [LiftItem(np.asarray(f, np.float64).reshape(1, -1), o, None, b, None)
                 for f, o, b in zip(first_frames, objects, base_poses_world)]
        self.worlds = worlds = LiftWorlds(sim, slots, batch or n, self.device)
        checked = [worlds.check(it, i) for i, it in enumerate(items)]
        for i, k in enumerate(key):
            if k is not None and not 0 <= k < self.horizon_steps[i]:
                raise ValueError(f"episode {i}: key_frame {k} is outside its {self.horizon_steps[i]} frames")
        objs, parts, world_object = distinct_objects([o.parts_obj_m for o in objects], worlds._object_model(items))
        sm = slot_model(sim.build_spec, objs, parts, world_object, [b for b, _ in checked],
                        mjm.base_body_name(sim.hand), slots, batch or n, f"{sim.urdf} (mjwarp episodes)")
        self.m = m = sm.model
        clear_autoreset(m)
        self.obj_body = sm.obj_body
        act, self.obj_dof, qpos0, ctrl0, _ = worlds._start(m, items, [q for _, q in checked])
        self.qadr = np.array([m.jnt_qposadr[m.joint(nm).id] for nm in sim.joint_names])
        col = {nm: i for i, nm in enumerate(sim.joint_names)}
        self._actuated_cols = np.array([col[nm] for nm in sim.kin.actuated_names], np.int64)
        role = worlds._roles(m, sm.obj_body)
        links = hand_link_bodies(m, sim.hand.links)
        self.link_names, self._link_bodies = list(links), np.array(list(links.values()), np.int64)
        self.n = n
        with wp.ScopedDevice(self.device):
            self.model, self.data, self.com0 = start_worlds(mjw, sm, n, self.buffers, qpos0, ctrl0)
            self.s = s = WorldState(n, len(sim.hand.links), int(self.horizon_steps.max()))
            s.key_frame = wp.array(np.asarray([-1 if k is None else k for k in key], np.int32), dtype=int)
            s.last_frame = wp.array((self.horizon_steps - 1).astype(np.int32), dtype=int)
            self._targets = wp.zeros((n, len(act)), dtype=float)
            self._act = wp.array(act.astype(np.int32), dtype=int)
            self._role = wp.array(role.astype(np.int32), dtype=int)
        self._frames = 0
        self._graph = None  # a CUDA graph of one frame (captured at the second frame on a CUDA device)
        self._host = self._read()

    @property
    def num_episodes(self) -> int:
        return self.n

    @property
    def finger_of(self) -> dict[str, str]:
        return self.sim.finger_of

    # -- stepping -------------------------------------------------------------------------------
    def _frame(self) -> None:
        """One control frame's launches (LiftWorlds.run's frame, the targets from ``_targets``)."""
        mjw, sim, s, m, data, model = self.mjw, self.sim, self.s, self.m, self.data, self.model
        p, n = sim.params, self.n
        wp.launch(set_ctrl_now, dim=(n, self._act.shape[0]), inputs=[self._targets, self._act, data.ctrl])
        for _ in range(sim.steps_per_frame * sim.mj.substeps):
            mjw.step(model, data)
            wp.launch(K.check_state, dim=n, inputs=[s.clock, sim.mj.substeps, m.nq, m.nv, data.qpos, data.qvel,
                                                     data.qacc, self.obj_body, data.xipos, data.xpos, data.xquat,
                                                     s.stop, s.stop_step, s.frames_run, s.steps_run, s.unstable,
                                                     s.unstable_frame, s.final_com, s.final_pos, s.final_quat])
            wp.launch(K.reduce_contacts, dim=data.naconmax,
                      inputs=[s.clock, data.nacon, data.naconmax, data.contact.geom, data.contact.dist,
                              data.contact.worldid, self._role, s.stop, float(p.touch_distance_m), s.last_touch_step,
                              s.start_depth])
            wp.launch(K.check_start, dim=n, inputs=[s.clock, s.nlink, float(p.start_penetration_tol_m), s.start_depth,
                                                     self.obj_body, data.xipos, data.xpos, data.xquat, s.stop,
                                                     s.stop_step, s.frames_run, s.steps_run, s.final_com, s.final_pos,
                                                     s.final_quat])
            wp.launch(K.tick_step, dim=1, inputs=[s.clock])
        wp.launch(K.end_frame, dim=n, inputs=[s.clock, sim.steps_per_frame, m.nq, m.nv, data.qpos, data.qvel,
                                               self.obj_body, self.obj_dof, data.xipos, data.xpos, data.xquat,
                                               data.xmat, float(p.max_object_speed_m_s), s.key_frame, s.last_frame,
                                               s.stop, s.stop_step, s.frames_run, s.steps_run, s.unstable,
                                               s.unstable_frame, s.speed_seen, s.max_speed_seen, s.key_com, s.has_key,
                                               s.final_com, s.final_pos, s.final_quat])
        wp.launch(K.tick_frame, dim=1, inputs=[s.clock])

    def step(self, actions: np.ndarray) -> None:
        """Every world one control frame towards its row of ``actions`` (N, 6 + A); a done world
        steps too (its observation stays frozen at its stop)."""
        actions = np.asarray(actions, np.float64)
        if actions.shape != (self.n, ROOT_DOF + self.sim.num_actuated):
            raise ValueError(f"actions of shape {actions.shape}, expected ({self.n}, "
                             f"{ROOT_DOF + self.sim.num_actuated})")
        q = self.sim.joint_targets(self.sim.check_targets(actions))
        with wp.ScopedDevice(self.device):
            self._targets.assign(q.astype(np.float32))  # the frame's targets: a copy into the captured buffer
            self._launch_frame()
            self._host = self._read()
        self._frames += 1

    def _launch_frame(self) -> None:
        """One frame: eagerly on a CPU and for the first frame (it loads the kernels); on a CUDA
        device the later ones as one captured graph replayed (the launches of a frame are the same
        every time: the clock and the targets live on the device)."""
        if not wp.get_device(self.device).is_cuda or self._frames == 0 or self._graph is False:
            self._frame()
            return
        if self._graph is None:
            try:
                with wp.ScopedCapture() as capture:
                    self._frame()
            except Exception as e:  # a failed capture ran nothing: go on with plain launches
                warnings.warn(f"mjwarp episodes: CUDA graph capture failed ({e}); launching every frame")
                self._graph = False
                self._frame()
                return
            self._graph = capture.graph
        wp.capture_launch(self._graph)

    def _read(self) -> dict[str, np.ndarray]:
        """The state the policy and the camera see (one device -> host copy per frame)."""
        b, links = self.obj_body, self._link_bodies
        xpos, xmat = self.data.xpos.numpy(), self.data.xmat.numpy()
        return {"qpos": self.data.qpos.numpy(), "xpos": xpos[:, b].astype(np.float64),
                "xmat": xmat[:, b].astype(np.float64), "xipos": self.data.xipos.numpy()[:, b],
                "link_xpos": xpos[:, links].astype(np.float64), "link_xmat": xmat[:, links].astype(np.float64),
                "stop": self.s.stop.numpy()}

    # -- state ----------------------------------------------------------------------------------
    def frames(self) -> np.ndarray:
        """(N,) control frames each episode has run (a stopped world's count stays)."""
        return np.where(self._host["stop"] != K.STOP_NONE, self.s.frames_run.numpy(), self._frames).astype(np.int64)

    def done(self) -> np.ndarray:
        """(N,) bool: the world stopped (its horizon, a start penetration or an instability)."""
        return self._host["stop"] != K.STOP_NONE

    def hand_qpos(self) -> np.ndarray:
        """(N, 6 + A) the hands' joint values in the action layout."""
        q = self._host["qpos"][:, self.qadr].astype(np.float64)
        return np.concatenate([q[:, :ROOT_DOF], q[:, self._actuated_cols]], axis=1)

    def part_poses_world(self) -> list[dict[str, np.ndarray]]:
        """Per world, ``{"object": (4, 4)}`` the object frame's world pose."""
        out = []
        for w in range(self.n):
            pose = np.eye(4)
            pose[:3, :3] = self._host["xmat"][w].reshape(3, 3)
            pose[:3, 3] = self._host["xpos"][w]
            out.append({"object": pose})
        return out

    def hand_link_poses_world(self) -> list[dict[str, np.ndarray]]:
        """Per world, hand link name (the URDF's) -> (4, 4) world pose of the link frame (the
        camera's occluders; MuJoCo C's :meth:`MujocoSteppedRollout.hand_link_poses_world`)."""
        pos, mat = self._host["link_xpos"], self._host["link_xmat"]
        out = []
        for w in range(self.n):
            poses = np.tile(np.eye(4), (len(self.link_names), 1, 1))
            poses[:, :3, :3] = mat[w].reshape(-1, 3, 3)
            poses[:, :3, 3] = pos[w]
            out.append(dict(zip(self.link_names, poses)))
        return out

    def object_heights_m(self) -> np.ndarray:
        """(N,) the objects' frame heights z [m]."""
        return self._host["xpos"][:, 2].copy()

    def observations(self) -> list[RolloutObservation]:
        """Per world, what its rollout did so far (the lift call's observation), for the verdict."""
        with wp.ScopedDevice(self.device):
            overflow = self.data.overflow.numpy()
            host = self.s.download()
        wall = (time.perf_counter() - self._t0) / self.n
        return [self.worlds._observation(w, self.com0[w], host, int(overflow[w]), self.buffers, wall)
                for w in range(self.n)]
