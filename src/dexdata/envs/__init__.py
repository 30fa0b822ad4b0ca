"""The Dex1B benchmark environments (ManiSkill3, CPU PhysX, no renderer): importing this package
registers ``DexLift-<hand>-v1`` and ``DexArticulate-<hand>-v1`` for every hand of the config's
hand registry (docs/benchmark.md, "Environments").

* :mod:`~dexdata.envs.tasks`: :class:`DexEnv` and the task classes, the registration;
* :mod:`~dexdata.envs.source`: a release's task, hand and split (rows, physics parameters, files);
* :mod:`~dexdata.envs.camera`: the ray-cast single-view object point cloud;
* :mod:`~dexdata.envs.replay`: :func:`observation_table`, every demonstration replayed in the env.
"""

from dexdata.envs.camera import CameraParams, ObjectCamera, hand_link_meshes
from dexdata.envs.replay import observation_schema, observation_table
from dexdata.envs.source import SPLITS, ReleaseSource
from dexdata.envs.tasks import DexArticulateEnv, DexEnv, DexLiftEnv, env_id, make_env, register_all, registry_hands

REGISTERED_IDS = register_all(registry_hands())


def registered_ids() -> list[str]:
    """Every ``gym.make`` id this package registered."""
    return list(REGISTERED_IDS)


__all__ = ["CameraParams", "DexArticulateEnv", "DexEnv", "DexLiftEnv", "ObjectCamera", "REGISTERED_IDS",
           "ReleaseSource", "SPLITS", "env_id", "hand_link_meshes", "make_env", "observation_schema",
           "observation_table", "register_all", "registered_ids", "registry_hands"]
