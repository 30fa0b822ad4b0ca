"""The trajectory rollout core in MuJoCo (C, CPU): :class:`MujocoRollout`, the lift rollouts of the
``mujoco`` backend.

The same rollout as :class:`dexdata.physics.sapien.TrajectorySimulator` (docs/simulate.md,
"Rollout"): the floating hand's ``sim_floating.urdf``, the table and the object in one model
(:mod:`dexdata.physics.mujoco.model`), ``(F, 6 + A)`` drive targets, ``steps_per_frame`` physics
steps per control frame (each ``MujocoParams.substeps`` MuJoCo steps, contacts read after every one), frame 0 the initial state (qpos set to it, zero velocity), mimic joints
driven from their sources in software. After every step the contacts of ``MjData.contact`` are
read: MuJoCo's ``mj_step`` detects contacts at the state the step starts from, so after the first
step they are those of the initial state (the start-penetration check), as in PhysX.

Fresh state per item: a model is compiled once per hand and object geometry (cached; compiling
costs ~50 ms) and every rollout gets a new ``MjData`` (no warm start, contact or solver state
carried over), with the base pose written into the model's ``body_pos`` / ``body_quat`` before
it starts, so a rollout depends on its item only.

MuJoCo warnings are never ignored: a full contact or constraint buffer (``mjWARN_CONTACTFULL``,
``mjWARN_CNSTRFULL``) or a diverged state (``mjWARN_BADQACC``, ``_BADQPOS``, ``_BADQVEL``) stops the
rollout and labels it ``unstable`` with the warning in its detail (no contact is dropped silently).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np
import torch

from dexdata.hands.folders import SIM_FLOATING_URDF
from dexdata.hands.floating import FLOATING_JOINT_NAMES
from dexdata.physics.cache import file_key, hand_model, remember
from dexdata.physics.mujoco import model as mjm
from dexdata.physics.mujoco.articulated import ARTICULATED_PREFIX, add_articulated, link_body_name
from dexdata.physics.mujoco.params import DEFAULT_MUJOCO, MujocoParams
from dexdata.physics.params import RolloutParams, SimParams
from dexdata.physics.tasks import REACH_MARGIN_M, check_rollout_targets, finger_chains, lift_decided
from dexdata.physics.types import (
    ROOT_DOF,
    ArticulatedSimObject,
    ArticulationObservation,
    RolloutObservation,
    SimObject,
    base_pose,
    check_articulated_object,
    check_object,
)

WATCHED_WARNINGS = {  # MuJoCo warnings that end a rollout as unstable
    mujoco.mjtWarning.mjWARN_CONTACTFULL: "contact buffer full (contacts would be dropped)",
    mujoco.mjtWarning.mjWARN_CNSTRFULL: "constraint buffer full (contacts would be dropped)",
    mujoco.mjtWarning.mjWARN_BADQACC: "non-finite acceleration (diverged)",
    mujoco.mjtWarning.mjWARN_BADQPOS: "bad joint positions (diverged)",
    mujoco.mjtWarning.mjWARN_BADQVEL: "bad joint velocities (diverged)",
}


def warning_text(data: mujoco.MjData) -> str | None:
    """The first watched MuJoCo warning raised in ``data`` (None if none)."""
    for w, text in WATCHED_WARNINGS.items():
        if data.warning[int(w)].number > 0:
            return f"mujoco {mujoco.mjtWarning(w).name}: {text}"
    return None


class _Compiled:
    """A compiled model of the hand, the table and one object geometry, with its lookups."""

    def __init__(self, model: mujoco.MjModel, hand: mjm.UrdfHand, joint_names: Sequence[str]):
        self.model = model
        m = model
        self.base_body = m.body(mjm.base_body_name(hand)).id
        self.obj_body = m.body(mjm.OBJECT_NAME).id
        self.obj_qadr = m.jnt_qposadr[m.joint(mjm.OBJECT_NAME + "_free").id]
        self.obj_dadr = m.jnt_dofadr[m.joint(mjm.OBJECT_NAME + "_free").id]
        self.qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in joint_names])
        self.dadr = np.array([m.jnt_dofadr[m.joint(n).id] for n in joint_names])
        self.act = np.array([m.actuator(n).id for n in joint_names])
        hand_bodies = [m.body(n).id for n in hand.links]
        self.body_link = {b: m.body(b).name for b in hand_bodies}
        # geom -> role: >= 0 a hand link index, -1 the object, -2 the table, -3 anything else
        self.link_names = list(hand.links)
        idx = {n: i for i, n in enumerate(self.link_names)}
        role = np.full(m.ngeom, -3, np.int64)
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            if b == self.obj_body:
                role[g] = -1
            elif b in self.body_link:
                role[g] = idx[self.body_link[b]]
        role[m.geom(mjm.TABLE_NAME).id] = -2
        self.role = role


class _CompiledArticulated:
    """A compiled model of the hand, the table and one articulated object, with its lookups.

    Geom roles: >= 0 a hand link index, -1 the moving (interactable) link, -4 another object link,
    -2 the table, -3 anything else."""

    def __init__(self, model: mujoco.MjModel, hand: mjm.UrdfHand, joint_names: Sequence[str], obj: mjm.UrdfHand,
                 meta: dict):
        self.model = m = model
        self.base_body = m.body(mjm.base_body_name(hand)).id
        self.root_body = m.body(link_body_name(obj.root)).id
        self.qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in joint_names])
        self.act = np.array([m.actuator(n).id for n in joint_names])
        inter = meta["interactable"]
        self.joint_qadr = int(m.jnt_qposadr[m.joint(ARTICULATED_PREFIX + inter["joint"]).id])
        self.initial = [(int(m.jnt_qposadr[m.joint(ARTICULATED_PREFIX + j["name"]).id]), float(j["initial"]))
                        for j in meta["joints"]]
        self.moving_body = m.body(link_body_name(inter["link"])).id
        self.object_bodies = [m.body(link_body_name(n)).id for n in obj.links]
        self.object_body_names = {m.body(link_body_name(n)).id: n for n in obj.links}
        self.link_names = list(hand.links)
        idx = {n: i for i, n in enumerate(self.link_names)}
        hand_body = {m.body(n).id: n for n in hand.links}
        role = np.full(m.ngeom, -3, np.int64)
        obj_set = set(self.object_bodies)
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            if b == self.moving_body:
                role[g] = -1
            elif b in obj_set:
                role[g] = -4
            elif b in hand_body:
                role[g] = idx[hand_body[b]]
        role[m.geom(mjm.TABLE_NAME).id] = -2
        self.role = role


class MujocoRollout:
    """A floating hand, a table and one object in MuJoCo, a fresh ``MjData`` for every rollout.

    Args:
        model_dir: the hand's ``hand_model`` folder (``sim_floating.urdf``, ``model.json``).
        params: rollout constants (drives, friction, mass, thresholds). sim: time step, contact offset.
        mujoco: MuJoCo's contact and stepping constants (:class:`MujocoParams`, defaults if None).
    """

    def __init__(self, model_dir: str | Path, params: RolloutParams | None = None, sim: SimParams | None = None,
                 mujoco: MujocoParams | None = None):
        self.params = params or RolloutParams()
        self.sim = sim or SimParams()
        self.mj = mujoco or DEFAULT_MUJOCO
        model_dir = Path(model_dir)
        self.urdf = model_dir / SIM_FLOATING_URDF
        if not self.urdf.is_file():
            raise FileNotFoundError(f"{self.urdf}: the floating hand's simulation URDF is missing "
                                    f"(build the hand_model step first)")
        ratio = 1.0 / (self.params.control_hz * self.sim.timestep_s)
        self.steps_per_frame = int(round(ratio))
        if self.steps_per_frame < 1 or abs(ratio - self.steps_per_frame) > 1e-6:
            raise ValueError(f"control_hz {self.params.control_hz} and timestep_s {self.sim.timestep_s}: a control "
                             f"frame must be a whole number of physics steps (got {ratio:.4f})")
        self.spec, self.model, self.kin = hand_model(model_dir, self.urdf)
        self.hand = mjm.parse_urdf(self.urdf)
        movable = self.hand.movable_joints
        names = [j.name for j in movable]
        if names[:ROOT_DOF] != list(FLOATING_JOINT_NAMES):
            raise ValueError(f"{self.urdf}: the first movable joints are {names[:ROOT_DOF]}, expected the "
                             f"floating root joints {list(FLOATING_JOINT_NAMES)}")
        col = {n: i for i, n in enumerate(self.kin.joint_names)}
        missing = [n for n in names[ROOT_DOF:] if n not in col]
        if missing:
            raise ValueError(f"{self.urdf}: joints {missing} are not movable joints of hand {self.spec.name!r}")
        self.joint_names = names
        self._to_full = np.array([col[n] for n in names[ROOT_DOF:]], dtype=np.int64)
        p = self.params
        self.drives = ([mjm.Drive(p.root_stiffness_n_per_m, p.root_damping_n_s_per_m, p.root_force_limit_n)] * 3
                       + [mjm.Drive(p.root_rot_stiffness_nm_per_rad, p.root_rot_damping_nm_s_per_rad,
                                    p.root_rot_force_limit_nm)] * 3
                       + [mjm.Drive(p.finger_stiffness, p.finger_damping, p.finger_force_limit)] * (len(names) - 6))
        self.root_link = next(j.child for j in movable if j.name == FLOATING_JOINT_NAMES[-1])
        self.finger_of = finger_chains(self.spec, self.model)
        self.finger_links = set(self.finger_of)
        self._models: dict[tuple, _Compiled] = {}
        self.hand_reach_m = self._hand_reach()

    @property
    def num_actuated(self) -> int:
        return self.kin.num_actuated

    # -- models ---------------------------------------------------------------------------------
    def build_spec(self, parts_obj_m: Sequence[np.ndarray] | None) -> mujoco.MjSpec:
        """The scene's spec: options, table, hand and (unless None) the object."""
        p = self.params
        spec = mujoco.MjSpec()
        mjm.set_options(spec, self.sim, self.mj)
        mjm.add_table(spec, p.friction, self.sim, self.mj)
        mjm.add_hand(spec, self.hand, self.drives, p.friction, self.sim, p.hand_self_collision, mj=self.mj)
        if parts_obj_m is not None:
            mjm.add_object(spec, parts_obj_m, p.object_mass_kg, p.friction, self.sim, mj=self.mj)
        return spec

    def compiled(self, obj: SimObject) -> _Compiled:
        """The compiled model for ``obj``'s geometry (cached per parts digest)."""
        key = (mjm.parts_key(obj.parts_obj_m),)
        c = self._models.get(key)
        if c is None:
            model = mjm.compile_spec(self.build_spec(obj.parts_obj_m), f"{self.urdf} with object {obj.name!r}")
            c = remember(self._models, key, _Compiled(model, self.hand, self.joint_names))
        return c

    @staticmethod
    def articulated_key(obj: ArticulatedSimObject, meta: dict) -> tuple:
        """The model key of ``obj``: one compiled model per version of its folder's URDF and
        ``articulation.json`` (objects with the same key share a model; the root pose is per rollout)."""
        folder = Path(obj.folder)
        return ("articulated", file_key(folder / meta["urdf"]), file_key(folder / "articulation.json"))

    def compiled_articulated(self, obj: ArticulatedSimObject, meta: dict) -> _CompiledArticulated:
        """The compiled model for ``obj``'s folder (cached per version of its URDF and
        ``articulation.json``); the root's pose is written into the model per rollout."""
        folder = Path(obj.folder)
        key = self.articulated_key(obj, meta)
        c = self._models.get(key)
        if c is None:
            spec = self.build_spec(None)
            urdf = add_articulated(spec, folder, meta, self.params.friction, self.sim, self.mj)
            model = mjm.compile_spec(spec, f"{self.urdf} with articulated object {folder}")
            c = remember(self._models, key, _CompiledArticulated(model, self.hand, self.joint_names, urdf, meta))
        return c

    def _hand_reach(self) -> float:
        """An upper bound [m] on the distance from the root link's origin to any hand geom point in
        any joint configuration (SAPIEN's ``hand_reach_m``): body offsets down each chain, plus a
        slide joint's travel, plus each geom's centre offset and bounding radius."""
        c = mjm.compile_spec(self.build_spec(None), str(self.urdf))
        m = c
        root = m.body(self.root_link).id
        reach = {root: 0.0}
        bound = 0.0
        for b in range(m.nbody):
            if b not in reach:
                parent = int(m.body_parentid[b])
                if parent not in reach:
                    if b and any(m.geom_bodyid[g] == b for g in range(m.ngeom)):
                        return float("inf")
                    continue
                d = reach[parent] + float(np.linalg.norm(m.body_pos[b]))
                for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                    if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE:
                        d += float(np.abs(m.jnt_range[j]).max())
                reach[b] = d
            for g in range(m.ngeom):
                if m.geom_bodyid[g] == b:
                    bound = max(bound, reach[b] + float(np.linalg.norm(m.geom_pos[g]) + m.geom_rbound[g]))
        return bound

    def joint_targets(self, targets: np.ndarray) -> np.ndarray:
        """(F, 6 + A) root + actuated targets -> (F, J) values of the model's movable joints."""
        full = self.kin.full_joint_values(torch.as_tensor(targets[:, ROOT_DOF:], dtype=torch.float64)).numpy()
        return np.concatenate([targets[:, :ROOT_DOF], full[:, self._to_full]], axis=1)

    def check_targets(self, targets: np.ndarray) -> np.ndarray:
        return check_rollout_targets(targets, self.num_actuated)

    # -- one rollout ----------------------------------------------------------------------------
    def _separations(self, c: _Compiled, d: mujoco.MjData, with_table: bool) -> tuple[dict, dict]:
        """Per hand link, the smallest contact distance [m] to the object and (if asked) the table."""
        n = d.ncon
        obj: dict[str, float] = {}
        table: dict[str, float] = {}
        if not n:
            return obj, table
        geom = d.contact.geom[:n]
        dist = d.contact.dist[:n]
        r0, r1 = c.role[geom[:, 0]], c.role[geom[:, 1]]
        names = c.link_names
        for a, b, s in zip(r0.tolist(), r1.tolist(), dist.tolist()):
            if a < 0:
                a, b = b, a
            if a < 0 or b >= 0:
                continue
            into = obj if b == -1 else table if (b == -2 and with_table) else None
            if into is not None:
                link = names[a]
                into[link] = min(s, into.get(link, math.inf))
        return obj, table

    def _deepest_overlap(self, seps: Sequence[dict[str, float]]) -> tuple[float, list[str]]:
        """(deepest overlap [m] of a hand link with any of the bodies, 0 if none; links deeper than
        the tolerance): ``seps`` are per-body {hand link: contact distance} maps (SAPIEN's rule)."""
        depth: dict[str, float] = {}
        for sep in seps:
            for n, s in sep.items():
                depth[n] = max(depth.get(n, -np.inf), -s)
        deepest = float(max([0.0, *depth.values()]))
        return deepest, sorted(n for n, v in depth.items() if v > self.params.start_penetration_tol_m)

    def run(self, targets: np.ndarray, obj: SimObject, key_frame: int | None = None,
            base_pose_world: np.ndarray | None = None, stop_below_rise_m: float | None = None) -> RolloutObservation:
        """Drive the hand through ``targets`` (F, 6 + A) with ``obj`` at its start pose (the SAPIEN
        rollout's contract, :meth:`dexdata.physics.sapien.TrajectorySimulator.run`)."""
        t0 = time.perf_counter()
        base = base_pose(base_pose_world)
        check_object(obj)
        targets = self.check_targets(targets)
        q = self.joint_targets(targets)
        c = self.compiled(obj)
        m = c.model
        m.body_pos[c.base_body], m.body_quat[c.base_body] = mjm.pose_to_pos_quat(base)
        d = mujoco.MjData(m)
        pos, quat = mjm.pose_to_pos_quat(obj.pose_world)
        d.qpos[c.obj_qadr:c.obj_qadr + 7] = np.concatenate([pos, quat])
        d.qpos[c.qadr] = q[0]
        d.ctrl[c.act] = q[0]
        mujoco.mj_forward(m, d)
        p = self.params
        touch = p.touch_distance_m
        com0 = d.xipos[c.obj_body].copy()
        n_frames = len(q)
        root_body = m.body(self.root_link).id
        if stop_below_rise_m is not None and n_frames > 1 and np.isfinite(self.hand_reach_m):
            root_z = targets[:, :3] @ base[2, :3] + base[2, 3]
            root_z_later = np.append(np.minimum.accumulate(root_z[::-1])[::-1][1:], np.inf)
            com_obj = m.body_ipos[c.obj_body]
            radius = max(float(np.linalg.norm(np.asarray(v, np.float64) - com_obj, axis=1).max())
                         for v in obj.parts_obj_m)
            check = root_z_later - self.hand_reach_m - REACH_MARGIN_M > 0.0
        else:
            check = np.zeros(n_frames, bool)
        touched: set[str] = set()
        start_pen, start_links = 0.0, []
        key_com, max_speed, unstable, stopped = None, 0.0, None, None
        steps = frames_run = 0
        last_obj: dict[str, float] = {}
        substeps = self.mj.substeps
        for f in range(n_frames):
            d.ctrl[c.act] = q[f]
            for sub in range(self.steps_per_frame * substeps):
                mujoco.mj_step(m, d)
                if sub % substeps == 0:
                    steps += 1  # SimParams time steps begun
                warn = warning_text(d)
                if warn is not None:
                    unstable = f"frame {f}: {warn}"
                    break
                first = steps == 1 and sub == 0  # contacts of the initial state
                last_obj, table = self._separations(c, d, first)
                touched.update(n for n, s in last_obj.items() if s <= touch)
                if first:
                    start_pen, start_links = self._deepest_overlap((last_obj, table))
                    if start_links:
                        break
            frames_run = f + 1
            if start_links or unstable is not None:
                break
            unstable, speed = self._instability(c, d)
            max_speed = max(max_speed, speed) if math.isfinite(speed) else max_speed
            if unstable is not None:
                unstable = f"frame {f}: {unstable}"
                break
            if f == key_frame:
                key_com = d.xipos[c.obj_body].copy()
            if check[f] and not any(s <= touch for s in last_obj.values()):
                stopped = self._lift_decided(c, d, root_body, f, n_frames, float(com0[2]), float(stop_below_rise_m),
                                             float(root_z_later[f]), radius)
                if stopped is not None:
                    stopped = f"frame {f}: {stopped}"
                    break
        final = sorted(n for n, s in last_obj.items() if s <= touch)
        quat = d.xquat[c.obj_body].astype(np.float64).copy()
        return RolloutObservation(
            start_com_world_m=com0, final_com_world_m=d.xipos[c.obj_body].copy(),
            final_object_pos_world_m=d.xpos[c.obj_body].copy(),
            final_object_quat_wxyz=quat if quat[0] >= 0 else -quat,
            key_frame_com_world_m=key_com, start_penetration_m=start_pen,
            start_penetrating_links=start_links, touched_links=sorted(touched), final_contact_links=final,
            max_object_speed_m_s=float(max_speed), unstable=unstable, frames_run=frames_run, steps_run=steps,
            sim_seconds=steps * self.sim.timestep_s, wall_seconds=time.perf_counter() - t0, stopped_early=stopped,
        )

    def _art_separations(self, c: _CompiledArticulated, d: mujoco.MjData, with_table: bool) -> tuple[dict, dict, dict]:
        """Per hand link, the smallest contact distance [m] to the moving link, to the other object
        links and (if asked) to the table."""
        moving: dict[str, float] = {}
        other: dict[str, float] = {}
        table: dict[str, float] = {}
        n = d.ncon
        if not n:
            return moving, other, table
        geom = d.contact.geom[:n]
        r0, r1 = c.role[geom[:, 0]], c.role[geom[:, 1]]
        names = c.link_names
        into_of = {-1: moving, -4: other, -2: table if with_table else None}
        for a, b, s in zip(r0.tolist(), r1.tolist(), d.contact.dist[:n].tolist()):
            if a < 0:
                a, b = b, a
            if a < 0 or b >= 0:
                continue
            into = into_of.get(b)
            if into is not None:
                link = names[a]
                into[link] = min(s, into.get(link, math.inf))
        return moving, other, table

    def run_articulated(self, targets: np.ndarray, obj: ArticulatedSimObject, key_frame: int | None = None,
                        base_pose_world: np.ndarray | None = None) -> ArticulationObservation:
        """Drive the hand through ``targets`` (F, 6 + A) with the articulated object ``obj`` (root
        fixed at its pose, the interactable joint at its start value, every other joint at its
        ``initial``): SAPIEN's :meth:`~dexdata.physics.sapien.TrajectorySimulator.run_articulated`."""
        t0 = time.perf_counter()
        base = base_pose(base_pose_world)
        meta = check_articulated_object(obj)
        inter = meta["interactable"]
        targets = self.check_targets(targets)
        q = self.joint_targets(targets)
        c = self.compiled_articulated(obj, meta)
        m = c.model
        m.body_pos[c.base_body], m.body_quat[c.base_body] = mjm.pose_to_pos_quat(base)
        m.body_pos[c.root_body], m.body_quat[c.root_body] = mjm.pose_to_pos_quat(obj.pose_world)
        d = mujoco.MjData(m)
        for adr, value in c.initial:
            d.qpos[adr] = value
        if obj.joint_value is not None:
            d.qpos[c.joint_qadr] = float(obj.joint_value)
        d.qpos[c.qadr] = q[0]
        d.ctrl[c.act] = q[0]
        mujoco.mj_forward(m, d)
        p = self.params
        touch = p.touch_distance_m
        values = [float(d.qpos[c.joint_qadr])]
        touched: set[str] = set()
        other: set[str] = set()
        start_pen, start_links = 0.0, []
        key_value, max_speed, unstable = None, 0.0, None
        steps = frames_run = 0
        last_moving: dict[str, float] = {}
        substeps = self.mj.substeps
        for f in range(len(q)):
            d.ctrl[c.act] = q[f]
            for sub in range(self.steps_per_frame * substeps):
                mujoco.mj_step(m, d)
                if sub % substeps == 0:
                    steps += 1
                warn = warning_text(d)
                if warn is not None:
                    unstable = f"frame {f}: {warn}"
                    break
                first = steps == 1 and sub == 0
                last_moving, other_sep, table = self._art_separations(c, d, first)
                touched.update(n for n, s in last_moving.items() if s <= touch)
                other.update(n for n, s in other_sep.items() if s <= touch)
                if first:
                    start_pen, start_links = self._deepest_overlap((last_moving, other_sep, table))
                    if start_links:
                        break
            frames_run = f + 1
            if start_links or unstable is not None:
                break
            values.append(float(d.qpos[c.joint_qadr]))
            unstable, speed = self._articulation_instability(c, d)
            max_speed = max(max_speed, speed) if math.isfinite(speed) else max_speed
            if unstable is not None:
                unstable = f"frame {f}: {unstable}"
                break
            if f == key_frame:
                key_value = values[-1]
        final = sorted(n for n, s in last_moving.items() if s <= touch)
        return ArticulationObservation(
            object_name=obj.label, moving_link=str(inter["link"]), joint_name=str(inter["joint"]),
            joint_type=str(inter["type"]), opening_sign=int(inter["opening_sign"]), closed=float(inter["closed"]),
            open_target=float(inter["open_target"]), lower=float(inter["lower"]), upper=float(inter["upper"]),
            joint_values=np.asarray(values, np.float64), key_frame_joint_value=key_value,
            start_penetration_m=start_pen, start_penetrating_links=start_links, touched_links=sorted(touched),
            final_contact_links=final, touched_other_links=sorted(other),
            max_link_speed_m_s=float(max_speed), unstable=unstable, frames_run=frames_run, steps_run=steps,
            sim_seconds=steps * self.sim.timestep_s, wall_seconds=time.perf_counter() - t0,
        )

    def _articulation_instability(self, c: _CompiledArticulated, d: mujoco.MjData) -> tuple[str | None, float]:
        """(why the state is exploded or None, the fastest object link's centre-of-mass speed [m/s])."""
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            return "non-finite hand or object state", float("nan")
        res = np.zeros(6)
        name, speed = None, 0.0
        for b in c.object_bodies:
            mujoco.mj_objectVelocity(c.model, d, mujoco.mjtObj.mjOBJ_BODY, b, res, 0)
            s = math.sqrt(float(res[3:] @ res[3:]))
            if not math.isfinite(s):
                return "non-finite hand or object state", s
            if name is None or s > speed:
                name, speed = c.object_body_names[b], s
        if speed > self.params.max_object_speed_m_s:
            return f"object link {name!r} speed {speed:.1f} m/s > {self.params.max_object_speed_m_s:g} m/s", speed
        return None, speed

    @staticmethod
    def _velocity(c: _Compiled, d: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """(linear velocity of the centre of mass, angular velocity), world frame."""
        res = np.zeros(6)
        mujoco.mj_objectVelocity(c.model, d, mujoco.mjtObj.mjOBJ_BODY, c.obj_body, res, 0)
        return res[3:], res[:3]

    def _instability(self, c: _Compiled, d: mujoco.MjData) -> tuple[str | None, float]:
        v, _ = self._velocity(c, d)
        speed = math.sqrt(float(v @ v))
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all() and math.isfinite(speed)):
            return "non-finite hand or object state", speed
        if speed > self.params.max_object_speed_m_s:
            return f"object speed {speed:.1f} m/s > {self.params.max_object_speed_m_s:g} m/s", speed
        return None, speed

    def _lift_decided(self, c: _Compiled, d: mujoco.MjData, root_body: int, f: int, frames: int, com0_z: float,
                      rise_m: float, root_z_later: float, object_radius_m: float) -> str | None:
        """The SAPIEN rollout's early-stop rule (``TrajectorySimulator._lift_decided``, docs/simulate.md
        "Rollout"), on MuJoCo's state."""
        m = c.model
        g = float(np.linalg.norm(m.opt.gravity))
        hand_low = min(float(d.xpos[root_body][2]), root_z_later) - self.hand_reach_m - REACH_MARGIN_M
        com = d.xipos[c.obj_body].astype(np.float64)
        v, w = self._velocity(c, d)
        w_body = d.ximat[c.obj_body].reshape(3, 3).T @ w
        time_left_s = (frames - 1 - f) * self.steps_per_frame * self.sim.timestep_s
        return lift_decided(com, v, w_body, m.body_inertia[c.obj_body], float(m.body_mass[c.obj_body]), g, hand_low,
                            time_left_s, com0_z, rise_m, object_radius_m, np.asarray(mjm.TABLE_HALF_SIZE_M[:2]),
                            self.params.max_object_speed_m_s, f, frames)
