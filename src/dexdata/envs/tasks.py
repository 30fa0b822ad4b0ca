"""The benchmark tasks as ManiSkill3 environments: ``DexLift-<hand>-v1`` and
``DexArticulate-<hand>-v1`` for every hand of the config's hand registry (docs/benchmark.md,
"Environments").

A :class:`DexEnv` is a ManiSkill ``BaseEnv`` whose scene is the physics filter's own: each reset
reconfigures (``reconfiguration_freq=1``: a fresh PhysX scene per episode, as the filter rolls out
every trajectory in a new scene) with a :class:`~dexdata.physics.sapien.episode.SteppedRollout` of
the hand's :class:`~dexdata.physics.sapien.rollout.TrajectorySimulator` (same drives, friction,
object mass, time step and control rate as ``simulate_lift`` / ``simulate_articulation``), wrapped
in ManiSkill's ``ManiSkillScene``. CPU PhysX, one environment per process, no renderer, no agent:
the hand is driven by the action, one frame of the release's layout (root x, y, z [m], a, b, c
[rad] about the episode's base frame, then the actuated joints) per control step.

Episodes: a reset picks a demonstration of the split (``options={"demo_id": ...}``, else
``seed``: ``derive_seed(seed, "envs.episode") % N``, else the next one in ``demo_id`` order) and
starts from its scene: the object at its start pose, the hand at the demonstration's first frame.
An episode is truncated after the demonstration's frame count plus the filter's hold
(``hold_frames``): replaying the frames, then the last one held, is the filter's rollout.
``info["success"]`` is the filter's verdict (:func:`~dexdata.physics.tasks.lift_verdict` /
:func:`~dexdata.physics.tasks.articulation_verdict`) on the rollout so far, so at the last step it
is the filter's label; ``terminated`` is ``info["fail"]`` only (a start penetration or an
instability), never an early success.
"""

from __future__ import annotations

import gc

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector.utils import batch_space
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.envs.scene import ManiSkillScene
from mani_skill.utils.registration import register_env

from dexdata.config import DEFAULT_CONFIG_PATH, load_config
from dexdata.envs.camera import CameraParams, ObjectCamera, hand_link_meshes
from dexdata.envs.source import ReleaseSource
from dexdata.errors import ConfigError, ReleaseError
from dexdata.physics import ArticulatedSimObject, SimObject
from dexdata.physics.sapien.episode import SteppedRollout
from dexdata.physics.sapien.rollout import TrajectorySimulator
from dexdata.physics.tasks import articulation_verdict, hold_frames, lift_verdict, opening_of
from dexdata.seeding import derive_seed

ENV_VERSION = "v1"
TASK_PREFIX = {"lift": "DexLift", "articulation": "DexArticulate"}


def env_id(task: str, hand: str) -> str:
    """The ``gym.make`` id of a task and hand: ``DexLift-<hand>-v1`` / ``DexArticulate-<hand>-v1``."""
    return f"{TASK_PREFIX[task]}-{hand}-{ENV_VERSION}"


def _as_int(value, what: str) -> int:
    if abs(value - round(value)) > 1e-6:
        raise ReleaseError(f"{what} {value} is not a whole number of Hz (ManiSkill's sim and control rates are)")
    return int(round(value))


class DexEnv(BaseEnv):
    """One task and hand over one split of a release (module docstring).

    Args:
        release: the release folder (``data/releases/<name>/<version>``).
        split: ``train`` | ``test_seen`` | ``test_unseen`` (:mod:`dexdata.envs.source`).
        num_points: points of ``object_points_world_m``.
        split_seed, test_seen_fraction: the held-out draw of ``test_seen``.
        camera: :class:`~dexdata.envs.camera.CameraParams` fields overriding the defaults.
        hand_occlusion: the hand's links hide the object points behind them (the default, as in a
            depth view); False: the cloud of the object alone.
        kernel_cache: warp's kernel cache folder (None: warp's default).
        obs_mode: ``state_dict`` (a dict of tensors, batch dimension first).
        reward_mode: ``sparse`` (success 1, fail -1) or ``none``.
        sim_backend: ``cpu`` (CPU PhysX; the only one). render_mode: None (no renderer).
    """

    SUPPORTED_OBS_MODES = ("state_dict",)
    SUPPORTED_REWARD_MODES = ("sparse", "none")
    task: str = ""  # set by the task classes
    hand: str = ""  # set by the registered per-hand classes

    def __init__(self, *args, release=None, split: str = "train", num_points: int = 512, split_seed: int = 0,
                 test_seen_fraction: float = 0.2, camera: dict | None = None, hand_occlusion: bool = True,
                 kernel_cache: str | None = None,
                 obs_mode: str = "state_dict", reward_mode: str = "sparse", sim_backend: str = "cpu",
                 render_mode: str | None = None, num_envs: int = 1, **kwargs):
        if args:
            raise TypeError(f"{type(self).__name__}: pass keyword arguments only (got {len(args)} positional)")
        if not self.hand or self.task not in TASK_PREFIX:
            raise TypeError(f"{type(self).__name__} is not a registered task and hand: gym.make an id of "
                            f"dexdata.envs.registered_ids()")
        if release is None:
            raise ValueError(f"{env_id(self.task, self.hand)}: pass release=<release folder>")
        if num_envs != 1:
            raise ValueError(f"{env_id(self.task, self.hand)}: CPU PhysX runs one environment per process "
                             f"(num_envs={num_envs}); vectorise with ManiSkill's CPUGymWrapper in gymnasium's "
                             f"AsyncVectorEnv")
        if sim_backend not in ("cpu", "physx_cpu"):
            raise ValueError(f"{env_id(self.task, self.hand)}: sim_backend {sim_backend!r}: only 'cpu' (the filter's "
                             f"CPU PhysX) is supported")
        if render_mode is not None:
            raise ValueError(f"{env_id(self.task, self.hand)}: render_mode {render_mode!r}: the environments have no "
                             f"renderer (render_mode=None); the point cloud is ray cast")
        if int(num_points) < 1:
            raise ValueError(f"{env_id(self.task, self.hand)}: num_points {num_points} must be >= 1")
        for key in ("robot_uids", "reconfiguration_freq", "sim_config", "render_backend"):
            if key in kwargs:
                raise ValueError(f"{env_id(self.task, self.hand)}: {key} is fixed by the environment")
        self.source = ReleaseSource(release, self.task, self.hand, split, split_seed, test_seen_fraction)
        self.sim_params, self.rollout_params, self.verdict_params = self.source.physics_params()
        self.simulator = TrajectorySimulator(self.source.hand_model_dir, self.rollout_params, self.sim_params)
        self.num_points = int(num_points)
        self.camera_params = CameraParams(**(camera or {}))
        self.hand_occlusion = bool(hand_occlusion)
        self._hand_meshes = hand_link_meshes(self.simulator.model, self.source.hand_model_dir) if hand_occlusion else {}
        self.kernel_cache = kernel_cache
        self._cameras: dict[tuple, ObjectCamera] = {}
        self._next_episode = 0
        self.demo = None
        self.rollout: SteppedRollout | None = None
        self.horizon_steps = 0
        self.num_visible_points = 0
        sim_config = {"sim_freq": _as_int(1.0 / self.sim_params.timestep_s, "1 / objects.sim.timestep_s"),
                      "control_freq": _as_int(self.source.control_hz, "the release's control_hz")}
        super().__init__(num_envs=1, obs_mode=obs_mode, reward_mode=reward_mode, render_mode=None,
                         sim_backend="physx_cpu", render_backend="none", sim_config=sim_config,
                         reconfiguration_freq=1, robot_uids=None, **kwargs)
        lo, hi = (t.numpy() for t in self.simulator.kin.joint_limits())
        width = 6 + self.simulator.num_actuated
        self.single_action_space = gym.spaces.Box(
            low=np.concatenate([np.full(6, -np.inf), lo]).astype(np.float32),
            high=np.concatenate([np.full(6, np.inf), hi]).astype(np.float32), shape=(width,), dtype=np.float32)
        self._orig_single_action_space = self.single_action_space
        self.action_space = batch_space(self.single_action_space, 1)

    # -- episodes -------------------------------------------------------------------------------
    def _pick(self, seed, demo_id):
        demos = self.source.demos
        if demo_id is not None:
            return self.source.demo(str(demo_id))
        if seed is not None:
            s = seed[0] if np.iterable(seed) else seed
            return demos[derive_seed(int(s), "envs.episode") % len(demos)]
        demo = demos[self._next_episode % len(demos)]
        self._next_episode += 1
        return demo

    def reset(self, seed=None, options=None):
        options = dict(options or {})
        self.demo = self._pick(seed, options.pop("demo_id", None))
        self.horizon_steps = len(self.demo.frames) + hold_frames(self.verdict_params, self.source.control_hz)
        options["reconfigure"] = True
        obs, info = super().reset(seed=seed, options=options)
        info.update(demo_id=self.demo.demo_id, object_id=str(self.demo.row["object_id"]),
                    horizon_steps=self.horizon_steps,
                    base_quat_wxyz_world=torch.tensor([self.demo.row["base_quat_wxyz_world"]], dtype=torch.float32))
        return obs, info

    def _sim_object(self, demo):
        row = demo.row
        if self.task == "articulation":
            return ArticulatedSimObject(self.source.articulated_dir(row["object_id"]), demo.object_pose_world)
        coacd = self.source.coacd_dir(row["object_id"])
        try:
            return SimObject.from_coacd_dir(coacd, row["object_scale_m"], row["object_pos_world_m"],
                                            row["object_quat_wxyz_world"])
        except FileNotFoundError as exc:
            raise ReleaseError(f"{coacd}: object {row['object_id']!r} of {demo.demo_id} has no convex parts in the "
                               f"release's work folder ({exc})") from exc

    def _camera(self, demo) -> ObjectCamera:
        key = (str(demo.row["object_id"]), float(demo.row["object_scale_m"]))
        if key not in self._cameras:
            scale = key[1] if self.task == "lift" else 1.0
            parts = {n: (np.asarray(m.vertices, np.float64) * scale, np.asarray(m.faces))
                     for n, m in self.source.object_meshes(key[0]).items()}
            self._cameras[key] = ObjectCamera(parts, self.camera_params, self.kernel_cache, self._hand_meshes)
        return self._cameras[key]

    # -- ManiSkill hooks --------------------------------------------------------------------------
    def _setup_scene(self):
        demo = self.demo
        try:
            obj = self._sim_object(demo)
            self.rollout = SteppedRollout(self.simulator, obj, demo.frames[0], demo.base_pose_world,
                                          int(demo.row["key_frame"]))
        except FileNotFoundError as exc:
            raise ReleaseError(f"{self.source.path}: {demo.demo_id}: {exc}") from exc
        self.scene = ManiSkillScene([self.rollout.scene], sim_config=self.sim_config, device=self.device,
                                    parallel_in_single_scene=False, backend=self.backend)

    def _load_agent(self, options, initial_agent_poses=None, build_separate=False):
        self.agent = None  # the hand is the filter's floating hand, driven by _step_action

    def _step_action(self, action):
        if action is None:
            raise ValueError(f"{env_id(self.task, self.hand)}: step needs an action (one frame of joint targets)")
        a = action.detach().cpu().numpy() if isinstance(action, torch.Tensor) else np.asarray(action)
        a = np.asarray(a, np.float64)
        width = 6 + self.simulator.num_actuated
        if a.shape not in ((width,), (1, width)):
            raise ValueError(f"{env_id(self.task, self.hand)}: action of shape {a.shape}, expected ({width},) or "
                             f"(1, {width}): root x, y, z, a, b, c, then the {width - 6} actuated joints")
        self.rollout.step(a.reshape(width))
        return torch.as_tensor(a.reshape(1, width), dtype=torch.float32)

    def step(self, action):
        obs, reward, _, _, info = super().step(action)
        terminated = info["fail"].clone()
        truncated = self.elapsed_steps >= self.horizon_steps
        return obs, reward, terminated, truncated, info

    def evaluate(self) -> dict:
        r = self.rollout
        if r is None:
            return {}
        obs = r.observation()
        if self.task == "lift":
            success, reason = lift_verdict(obs, self.verdict_params, self.simulator.finger_of)
            extra = {"lift_height_m": torch.tensor([r.lift_height_m()], dtype=torch.float32)}
        else:
            success, reason = articulation_verdict(obs, self.verdict_params, self.simulator.finger_of)
            extra = {"part_opening": torch.tensor([opening_of(obs)[0]], dtype=torch.float32)}
        return {"success": torch.tensor([success]), "fail": torch.tensor([r.failed]), "failure_reason": reason,
                **extra}

    def _get_obs_state_dict(self, info: dict):
        r = self.rollout
        links = r.hand_link_poses_world() if self.hand_occlusion else None
        points, self.num_visible_points = self._camera(self.demo).points(r.part_poses_world(), self.num_points, links)
        obs = {"qpos": torch.tensor(r.hand_qpos(), dtype=torch.float32)[None],
               "object_points_world_m": torch.from_numpy(points)[None],
               "object_pose_world": torch.tensor(r.object_pose_world(), dtype=torch.float32)[None]}
        if self.task == "articulation":
            obs["part_qpos"] = torch.tensor([[r.joint_value()]], dtype=torch.float32)
        return obs

    def get_state_dict(self):
        return self.scene.get_sim_state()  # the rollout's bodies are not ManiSkill actors: empty

    def set_state_dict(self, state, env_idx=None):
        raise NotImplementedError(f"{env_id(self.task, self.hand)}: a PhysX state cannot be restored exactly "
                                  f"(contact pairs are not part of it); reset(options={{'demo_id': ...}}) instead")

    def _load_lighting(self, options):
        return None  # no renderer

    def _clear(self):
        """ManiSkill 3.0's ``BaseEnv._clear`` (viewer closed, agent, sensors, cameras, scene and
        hidden objects dropped) with a young-generation ``gc.collect(1)`` in place of its full
        collection, which is there to free GPU memory: on CPU PhysX the old scene goes with its
        last reference, and a full collection in a process holding torch, SAPIEN and warp costs
        ~0.25 s on every reset and close (docs/decisions.md)."""
        self._close_viewer()
        self.agent = None
        self._sensors = dict()
        self._human_render_cameras = dict()
        self.scene = None
        self._hidden_objects = []
        gc.collect(1)


class DexLiftEnv(DexEnv):
    """Lift the object by the filter's ``lift_height_m`` (less its tolerance) and hold it."""

    task = "lift"


class DexArticulateEnv(DexEnv):
    """Open the interactable part by 0.5 rad (revolute) or the drawer distance (prismatic)."""

    task = "articulation"


def registry_hands() -> list[str]:
    """The hands of the config's hand registry (``hands.registry`` of config/config.yaml)."""
    return sorted(load_config()["hands"]["registry"])


def make_env(task: str, hand: str, **kwargs) -> gym.Env:
    """``gym.make(env_id(task, hand), **kwargs)``, after checking the task and hand: ConfigError
    naming the config file for a task that is not ``lift`` / ``articulation`` or a hand that is not
    in its ``hands.registry``."""
    if task not in TASK_PREFIX:
        raise ConfigError(f"task {task!r} has no benchmark environment (tasks: {', '.join(TASK_PREFIX)})")
    hands = registry_hands()
    if hand not in hands:
        raise ConfigError(f"{DEFAULT_CONFIG_PATH}: hand {hand!r} is not in hands.registry (hands: {', '.join(hands)})")
    return gym.make(env_id(task, hand), **kwargs)


def register_all(hands) -> list[str]:
    """Register ``DexLift-<hand>-v1`` and ``DexArticulate-<hand>-v1`` for ``hands``; the ids.

    Through ManiSkill's ``register_env`` (its registry and gymnasium's); the gymnasium spec then
    drops ManiSkill's TimeLimit wrapper, which with no fixed ``max_episode_steps`` reports every
    step as not truncated: an episode's length is its demonstration's (docs/decisions.md)."""
    ids = []
    for hand in hands:
        for task, base in (("lift", DexLiftEnv), ("articulation", DexArticulateEnv)):
            uid = env_id(task, hand)
            name = f"{base.__name__[:-3]}{''.join(p.title() for p in hand.split('_'))}Env"
            cls = globals().get(name)
            if cls is None:
                cls = type(name, (base,), {"hand": hand, "__module__": __name__,
                                           "__doc__": f"{base.__doc__} Hand {hand!r}."})
                globals()[name] = cls
            if uid not in gym.registry:
                register_env(uid, max_episode_steps=None)(cls)
                gym.registry[uid].additional_wrappers = ()
            ids.append(uid)
    return ids

