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
from types import SimpleNamespace

import pytest

from dexdata.devices import (COMPUTE_MARK, DeviceError, default_lock_dir, describe_device, lease_device,
                             read_compute, visible_cuda_ids)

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


# -- what a job ran on (describe_device, the job log's line, read_compute) ------------------------------

# nvidia-smi's header as a driver 550 prints it (the stand-in prints it whatever its arguments)
NVIDIA_SMI_HEADER = textwrap.dedent("""\
    #!/bin/sh
    cat <<'END'
    +-----------------------------------------------------------------------------------------+
    | NVIDIA-SMI 550.54.15              Driver Version: 550.54.15      CUDA Version: 12.4     |
    |-----------------------------------------+------------------------+----------------------+
    END
""")


def _stand_in_nvidia_smi(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    exe = folder / "nvidia-smi"
    exe.write_text(NVIDIA_SMI_HEADER)
    exe.chmod(0o755)
    return folder


def test_a_cpu_device_is_described_as_cpu():
    assert describe_device("cpu") == {"device": "cpu", "kind": "cpu"}
    assert describe_device("mps") == {"device": "mps", "kind": "mps"}


def test_a_cuda_device_is_described_from_torch_cuda_and_nvidia_smi(tmp_path, monkeypatch):
    """The CUDA branch, with torch.cuda's queries answered by a stand-in H100 and nvidia-smi by a
    stand-in script on PATH (no GPU here)."""
    import torch

    asked = []

    def properties(index):
        asked.append(index)
        return SimpleNamespace(name="NVIDIA H100 80GB HBM3", total_memory=85_029_158_912, major=9, minor=0)

    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "current_device", lambda: 0)
    monkeypatch.setattr(torch.cuda, "get_device_properties", properties)
    monkeypatch.setattr(torch.version, "cuda", "12.4")
    monkeypatch.setenv("PATH", f"{_stand_in_nvidia_smi(tmp_path / 'bin')}{os.pathsep}{os.environ['PATH']}")
    assert describe_device("cuda:3") == {
        "device": "cuda:3", "kind": "cuda", "name": "NVIDIA H100 80GB HBM3", "memory_gib": 79.2,
        "capability": "9.0", "cuda_runtime": "12.4", "driver": "550.54.15", "cuda_driver": "12.4"}
    assert describe_device("cuda")["device"] == "cuda" and asked == [3, 0]  # plain cuda: the current device
    # no nvidia-smi on PATH: the driver's versions are unknown (None), the card's facts stay
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    d = describe_device("cuda:0")
    assert d["driver"] is None and d["cuda_driver"] is None and d["name"] == "NVIDIA H100 80GB HBM3"


def test_cuda_without_torch_cuda_is_described_with_unknown_facts(monkeypatch, tmp_path):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    monkeypatch.setenv("PATH", str(tmp_path))
    d = describe_device("cuda:0")
    assert d["kind"] == "cuda" and d["name"] is None and d["memory_gib"] is None and d["driver"] is None


# a job's entry point as the stages' are: logging to stderr (the rule's log), a lease around the work
JOB = textwrap.dedent("""
    import sys
    from dexdata.cli_util import setup_logging
    from dexdata.devices import lease_device
    setup_logging()
    with lease_device(sys.argv[1]) as device:
        print("working on", device, file=sys.stderr)
""")


def test_a_lease_logs_what_the_job_runs_on_and_read_compute_reads_it(tmp_path):
    log = tmp_path / "logs" / "seed" / "seed_grasps" / "inspire" / "shard-0000.log"
    log.parent.mkdir(parents=True)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    with open(log, "w") as f:  # as the rule's shell line does: `> {log} 2>&1`
        subprocess.run([sys.executable, "-c", JOB, "cpu"], stdout=f, stderr=subprocess.STDOUT, env=env, check=True)
    text = log.read_text()
    assert COMPUTE_MARK in text and "working on cpu" in text
    assert read_compute(log) == [{"device": "cpu", "kind": "cpu"}]
    assert read_compute(tmp_path / "missing.log") == []
    log.write_text(text + f"2026-01-01 INFO dexdata.devices: {COMPUTE_MARK}{{not json\n")
    with pytest.raises(DeviceError, match=f"{log}:[0-9]+: a .* line that is not JSON"):
        read_compute(log)
    log.write_text(f"{COMPUTE_MARK}{{\"kind\": \"cpu\"}}\n")
    with pytest.raises(DeviceError, match="shard-0000.log:1: a .* line without a device"):
        read_compute(log)
