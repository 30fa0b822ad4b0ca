"""The session's local build of the smoke config (``smoke_build``, tests/dag/conftest.py: its
release holds lift and articulation demonstrations, which the fixture checks): every job that
starts warp starts it with the DAG's kernel cache (``kernel_cache``), none with warp's own default
folder (``~/.cache/warp``), as read from warp's start-up banner in the job logs."""

from __future__ import annotations

from smoke import kernel_caches_of_logs

# jobs of the smoke config whose commands launch warp kernels (each once in its DAG); the banner
# of each must name the run's kernel cache
WARP_JOBS = ("assets/fit_hand_spheres", "assets/find_hand_contacts", "seed/seed_grasps",
             "articulation/seed_articulation", "trajectories/plan_trajectories", "articulation/plan_articulation",
             "generate/seed_dataset", "generate/arti_seed_dataset", "generate/generate_summary",
             "simulate/preview_trajectories")


def test_every_job_that_starts_warp_uses_the_dags_kernel_cache(smoke_build):
    caches = kernel_caches_of_logs(smoke_build)
    started = {"/".join(log.split("/")[1:3]) for log in caches}
    assert started >= set(WARP_JOBS), sorted(set(WARP_JOBS) - started)
    cache = str(smoke_build.kernel_cache.resolve())
    elsewhere = {log: sorted(f for f in folders if not f.startswith(cache)) for log, folders in caches.items()}
    assert not any(elsewhere.values()), {log: f for log, f in elsewhere.items() if f}
