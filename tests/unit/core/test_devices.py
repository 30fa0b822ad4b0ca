"""dexdata.devices: a job started with ``cuda`` gets a CUDA device of its own (CPU-only here: the
visible devices are given, the slots are real flock leases held by real processes)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from dexdata.devices import DeviceError, default_lock_dir, lease_device, visible_cuda_ids

# a process that leases a device among `ids`, prints it, and holds it until `release` exists
HOLDER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from dexdata.devices import lease_device
    locks, release, ids = sys.argv[1], Path(sys.argv[2]), sys.argv[3].split(",")
    with lease_device("cuda", lock_dir=locks, visible=ids) as device:
        print(device, flush=True)
        while not release.exists():
            time.sleep(0.05)
""")


def _holder(locks: Path, release: Path, ids: list[str]) -> tuple[subprocess.Popen, str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(locks), str(release), ",".join(ids)],
                            stdout=subprocess.PIPE, text=True, env=env)
    return proc, proc.stdout.readline().strip()


def test_visible_ids_read_as_cuda_reads_them():
    assert visible_cuda_ids({"CUDA_VISIBLE_DEVICES": "0,2, 5"}) == ["0", "2", "5"]
    assert visible_cuda_ids({"CUDA_VISIBLE_DEVICES": ""}) == []
    assert visible_cuda_ids({"CUDA_VISIBLE_DEVICES": "-1"}) == []
    assert visible_cuda_ids({"CUDA_VISIBLE_DEVICES": "1,-1,2"}) == ["1"]
    assert visible_cuda_ids({"CUDA_VISIBLE_DEVICES": "GPU-8a1b,GPU-77"}) == ["GPU-8a1b", "GPU-77"]


def test_cpu_and_explicit_devices_are_used_as_given(tmp_path):
    for device in ("cpu", "cuda:3", "cuda:0"):
        lease = lease_device(device, lock_dir=tmp_path, visible=["0", "1"])
        assert lease.device == device and not lease.held
    assert list(tmp_path.iterdir()) == []  # no lock taken
    with pytest.raises(DeviceError, match="'cuda:x': not cuda or cuda:<index>"):
        lease_device("cuda:x", lock_dir=tmp_path, visible=["0"])


def test_cuda_without_a_visible_device_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("CUDA_VISIBLE_DEVICES", "")
    with pytest.raises(DeviceError, match="no CUDA device is visible \\(CUDA_VISIBLE_DEVICES=''\\)"):
        lease_device("cuda", lock_dir=tmp_path)


def test_one_visible_device_is_device_0_without_a_lease(tmp_path):
    """A SLURM job with one GPU: the scheduler's CUDA_VISIBLE_DEVICES shows one device, cuda:0."""
    lease = lease_device("cuda", lock_dir=tmp_path, visible=["6"])
    assert lease.device == "cuda:0" and not lease.held


def test_concurrent_processes_get_distinct_devices_and_a_surplus_one_waits(tmp_path):
    locks, release = tmp_path / "locks", tmp_path / "release"
    ids = ["0", "1", "2", "3"]
    holders = [_holder(locks, release, ids) for _ in ids]
    try:
        assert sorted(device for _, device in holders) == ["cuda:0", "cuda:1", "cuda:2", "cuda:3"]
        assert sorted(p.name for p in locks.iterdir()) == [f"cuda-{i}.lock" for i in ids]
        start = time.monotonic()
        with pytest.raises(DeviceError, match="every one of the 4 device slots .* --resources gpu=4"):
            lease_device("cuda", lock_dir=locks, visible=ids, timeout_s=0.5, poll_s=0.05)
        assert time.monotonic() - start >= 0.5
    finally:
        release.touch()
        for proc, _ in holders:
            proc.wait(timeout=30)
    # every holder is gone: all four slots are free again
    leases = [lease_device("cuda", lock_dir=locks, visible=ids, timeout_s=0) for _ in ids]
    assert sorted(lease.device for lease in leases) == ["cuda:0", "cuda:1", "cuda:2", "cuda:3"]
    for lease in leases:
        lease.release()


def test_a_killed_holder_frees_its_device(tmp_path):
    locks, release = tmp_path / "locks", tmp_path / "never"
    ids = ["0", "1"]
    first, device = _holder(locks, release, ids)
    assert device == "cuda:0"
    with lease_device("cuda", lock_dir=locks, visible=ids, timeout_s=0) as second:
        assert second == "cuda:1"
        with pytest.raises(DeviceError):
            lease_device("cuda", lock_dir=locks, visible=ids, timeout_s=0.2, poll_s=0.05)
        first.send_signal(signal.SIGKILL)  # a crashed job: no cleanup of its own
        first.wait(timeout=30)
        third = lease_device("cuda", lock_dir=locks, visible=ids, timeout_s=5, poll_s=0.05)
        assert third.device == "cuda:0" and third.held
        third.release()


def test_a_waiting_job_gets_the_device_its_holder_releases(tmp_path):
    locks, release = tmp_path / "locks", tmp_path / "release"
    ids = ["0", "1"]
    holders = [_holder(locks, release, ids) for _ in ids]
    release_later = subprocess.Popen([sys.executable, "-c",
                                      f"import time, pathlib; time.sleep(0.5); pathlib.Path({str(release)!r}).touch()"])
    lease = lease_device("cuda", lock_dir=locks, visible=ids, timeout_s=30, poll_s=0.05)
    assert lease.device in ("cuda:0", "cuda:1") and lease.held
    lease.release()
    release_later.wait(timeout=30)
    for proc, _ in holders:
        proc.wait(timeout=30)


def test_locks_are_per_physical_device(tmp_path):
    """Jobs that see different subsets of a node's devices (CUDA_VISIBLE_DEVICES "3,5" and "5,7")
    lock the devices themselves: with 5 held, the second job gets 7, its cuda:1."""
    with lease_device("cuda", lock_dir=tmp_path, visible=["5", "3"]) as first:
        assert first == "cuda:0"  # device 5
        with lease_device("cuda", lock_dir=tmp_path, visible=["5", "7"], timeout_s=0) as second:
            assert second == "cuda:1"
            assert sorted(p.name for p in tmp_path.iterdir()) == ["cuda-5.lock", "cuda-7.lock"]


def test_the_lock_folder_is_per_host_and_user(monkeypatch, tmp_path):
    monkeypatch.setenv("DEXDATA_DEVICE_LOCKS", str(tmp_path / "mine"))
    assert default_lock_dir() == tmp_path / "mine"
    monkeypatch.delenv("DEXDATA_DEVICE_LOCKS")
    assert default_lock_dir().name == f"dexdata-devices-{os.getuid()}"
    assert Path(default_lock_dir()).parent.is_dir()
