"""Which device a job runs on: ``cuda`` resolved at run time to a CUDA device of its own.

A GPU job (``resources: gpu=1``, rules/common.smk ``gpus()``) is started with the config's device,
``cuda``. Where several CUDA devices are visible (``snakemake --cores 64 --resources gpu=8`` on an
eight-GPU node), the job leases one: an exclusive ``fcntl.flock`` on one of N lock files, one per
visible device, and runs on ``cuda:<slot>`` while it holds it. Concurrent jobs get distinct slots;
the lock goes with the process, so a job that crashes or is killed frees its slot. With all slots
held, a job waits for one (more GPU jobs at once than devices: ``--resources gpu=`` above the count).

- one visible device (a SLURM job with one GPU: the scheduler sets ``CUDA_VISIBLE_DEVICES``, or a
  single-GPU machine): ``cuda:0``, no lease;
- an explicit ``cuda:<k>``, ``cpu`` or any other device: used as given, no lease.

The lock files live on the host (``DEXDATA_DEVICE_LOCKS``, else ``<tmp>/dexdata-devices-<uid>``),
not in the work folder: devices belong to a host, every run on the host shares them, and ``flock``
is reliable on a local file system (not on every network one). A lock file is named after the
device's id in ``CUDA_VISIBLE_DEVICES`` (an index or a UUID), so jobs that see different subsets
of a node's devices lock the physical devices they see.

Entering a lease (``with lease_device(...)``) also logs what the job runs on, one line
``[dexdata-compute] {json}`` (:func:`describe_device`) in the job's log
(``logs/<stage>/<rule>/<key>.log``); :func:`read_compute` reads it back, and the release gathers
those lines into its manifest's ``compute`` (docs/release.md). The log is machine-specific already
(times, process ids), so no output of the job changes.
"""

from __future__ import annotations

import fcntl
import json
import logging
import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import IO, Any

from dexdata.errors import DexdataError

LOCKS_ENV = "DEXDATA_DEVICE_LOCKS"
COMPUTE_MARK = "[dexdata-compute] "  # the job log's line of what the job ran on (describe_device)
log = logging.getLogger("dexdata.devices")


class DeviceError(DexdataError):
    """A device that cannot be resolved: ``cuda`` with no CUDA device visible, a malformed name,
    no free slot within the wait."""


def visible_cuda_ids(environ: dict[str, str] | None = None) -> list[str]:
    """The ids of the CUDA devices this process sees, in CUDA's order (slot k is ``cuda:k``).

    ``CUDA_VISIBLE_DEVICES`` where set (read as CUDA reads it: the entries up to the first empty or
    negative one; ``""`` or ``-1`` hide every device), else the indices of the devices torch counts
    (none without torch or CUDA)."""
    env = os.environ if environ is None else environ
    listed = env.get("CUDA_VISIBLE_DEVICES")
    if listed is not None:
        ids = []
        for entry in (e.strip() for e in listed.split(",")):
            if not entry or entry.startswith("-"):
                break
            ids.append(entry)
        return ids
    try:
        import torch
    except ImportError:
        return []
    return [str(i) for i in range(torch.cuda.device_count())]


def default_lock_dir(environ: dict[str, str] | None = None) -> Path:
    env = os.environ if environ is None else environ
    if env.get(LOCKS_ENV):
        return Path(env[LOCKS_ENV])
    return Path(tempfile.gettempdir()) / f"dexdata-devices-{os.getuid()}"


class DeviceLease:
    """The device a job runs on and, where it leased one, the held lock (released by
    :meth:`release`, on leaving the ``with`` block, or when the process ends)."""

    def __init__(self, device: str, slot: int | None = None, lock: IO | None = None):
        self.device = device
        self.slot = slot
        self._lock = lock

    @property
    def held(self) -> bool:
        return self._lock is not None

    def release(self) -> None:
        if self._lock is not None:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()
            self._lock = None

    def __enter__(self) -> str:
        make_current(self.device)
        log.info("%s%s", COMPUTE_MARK, json.dumps(describe_device(self.device), sort_keys=True))
        return self.device

    def __exit__(self, *exc) -> None:
        self.release()

    def __repr__(self) -> str:
        return f"DeviceLease({self.device!r}, slot={self.slot}, held={self.held})"


def make_current(device: str) -> None:
    """Make ``cuda:<k>`` the current CUDA device of torch and warp, where CUDA is available, so that
    code asking for plain ``cuda`` (a physics backend's default device) lands on it too; nothing for
    another device or without CUDA."""
    m = _CUDA.match(str(device))
    if m is None or m.group(1) is None:
        return
    try:
        import torch
    except ImportError:
        return
    if not torch.cuda.is_available():
        return
    torch.cuda.set_device(int(m.group(1)))
    try:
        import warp
    except ImportError:
        return
    warp.set_device(str(device))  # warp's "cuda" alias is its current device (MuJoCo Warp's default)


_CUDA = re.compile(r"^cuda(?::(\d+))?$")


def _lock_name(device_id: str) -> str:
    return "cuda-" + re.sub(r"[^A-Za-z0-9_.-]", "_", device_id) + ".lock"


def _try_lock(path: Path) -> IO | None:
    f = open(path, "a+")
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        return None
    f.seek(0)
    f.truncate()
    f.write(f"pid {os.getpid()}\n")  # who holds it, for a person looking
    f.flush()
    return f


def lease_device(requested: str, lock_dir: str | Path | None = None, visible: list[str] | None = None,
                 timeout_s: float | None = None, poll_s: float = 0.2) -> DeviceLease:
    """The device a job started with ``requested`` runs on (module docstring).

    Args:
        requested: the job's ``--device`` (``cpu``, ``cuda``, ``cuda:<k>``, ...).
        lock_dir: where the slot lock files are (None: :func:`default_lock_dir`).
        visible: the visible CUDA device ids (None: :func:`visible_cuda_ids`).
        timeout_s: the longest wait for a free slot (None: no limit); then a DeviceError.
        poll_s: how often a waiting job tries the slots again.
    """
    m = _CUDA.match(str(requested))
    if m is None:
        if str(requested).startswith("cuda"):
            raise DeviceError(f"device {requested!r}: not cuda or cuda:<index>")
        return DeviceLease(str(requested))
    if m.group(1) is not None:
        return DeviceLease(str(requested))
    ids = visible_cuda_ids() if visible is None else list(visible)
    if not ids:
        shown = os.environ.get("CUDA_VISIBLE_DEVICES")
        raise DeviceError("device 'cuda' but no CUDA device is visible"
                          + (f" (CUDA_VISIBLE_DEVICES={shown!r})" if shown is not None else ""))
    if len(ids) == 1:
        return DeviceLease("cuda:0", slot=0)
    folder = Path(lock_dir) if lock_dir is not None else default_lock_dir()
    folder.mkdir(parents=True, exist_ok=True)
    start, waited = time.monotonic(), False
    while True:
        for slot, device_id in enumerate(ids):
            lock = _try_lock(folder / _lock_name(device_id))
            if lock is not None:
                log.info("device: cuda:%d (CUDA device %s, lock %s)", slot, device_id, folder / _lock_name(device_id))
                return DeviceLease(f"cuda:{slot}", slot=slot, lock=lock)
        if timeout_s is not None and time.monotonic() - start >= timeout_s:
            raise DeviceError(f"device 'cuda': every one of the {len(ids)} device slots under {folder} stayed "
                              f"held for {timeout_s:g} s (more GPU jobs at once than devices: run with "
                              f"--resources gpu={len(ids)})")
        if not waited:
            log.info("device: all %d slots under %s held; waiting for one", len(ids), folder)
            waited = True
        time.sleep(poll_s)


# -- what a job ran on -------------------------------------------------------------------------
def _nvidia_smi_versions(timeout_s: float = 10.0) -> dict[str, str | None]:
    """The NVIDIA driver's version and the CUDA version it supports, from ``nvidia-smi``'s header
    (``Driver Version: 550.54.15``, ``CUDA Version: 12.4``); None each where nvidia-smi is not on
    PATH or does not answer."""
    out = {"driver": None, "cuda_driver": None}
    exe = shutil.which("nvidia-smi")
    if exe is None:
        return out
    try:
        text = subprocess.run([exe], capture_output=True, text=True, timeout=timeout_s).stdout
    except (OSError, subprocess.SubprocessError):
        return out
    for key, label in (("driver", "Driver Version"), ("cuda_driver", "CUDA Version")):
        m = re.search(label + r":\s*([0-9][0-9.]*)", text)
        out[key] = m.group(1) if m else None
    return out


def describe_device(device: str) -> dict[str, Any]:
    """What a job started on ``device`` runs on (the manifest's ``compute`` entries, docs/release.md).

    Every entry has ``device`` (as the job uses it: ``cpu``, ``cuda:0``) and ``kind`` (``cpu``,
    ``cuda``, or the device's type for another one). A CUDA device adds, from torch.cuda:
    ``name`` (the card, e.g. ``NVIDIA H100 80GB HBM3``), ``memory_gib`` (its total memory),
    ``capability`` (``9.0``), ``cuda_runtime`` (the CUDA runtime torch was built with,
    ``torch.version.cuda``); and from ``nvidia-smi``: ``driver`` (the NVIDIA driver's version) and
    ``cuda_driver`` (the CUDA version that driver supports). A fact that cannot be read (torch without
    CUDA, no nvidia-smi) is None, never guessed."""
    device = str(device)
    m = _CUDA.match(device)
    if m is None:
        return {"device": device, "kind": device.split(":")[0]}
    out: dict[str, Any] = {"device": device, "kind": "cuda", "name": None, "memory_gib": None,
                           "capability": None, "cuda_runtime": None}
    try:
        import torch
    except ImportError:
        torch = None
    if torch is not None:
        out["cuda_runtime"] = torch.version.cuda
        if torch.cuda.is_available():
            index = int(m.group(1)) if m.group(1) is not None else torch.cuda.current_device()
            props = torch.cuda.get_device_properties(index)
            out.update(name=props.name, memory_gib=round(props.total_memory / 2**30, 1),
                       capability=f"{props.major}.{props.minor}")
    out.update(_nvidia_smi_versions())
    return out


def read_compute(log_path: str | Path) -> list[dict[str, Any]]:
    """The ``describe_device`` entries a job logged (:data:`COMPUTE_MARK` lines), in order; none for a
    job that leased no device or a missing log. A marked line that is not a JSON object is an error
    naming the log and the line."""
    path = Path(log_path)
    if not path.is_file():
        return []
    out = []
    for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        at = line.find(COMPUTE_MARK)
        if at < 0:
            continue
        try:
            entry = json.loads(line[at + len(COMPUTE_MARK):])
        except json.JSONDecodeError as exc:
            raise DeviceError(f"{path}:{number}: a {COMPUTE_MARK.strip()} line that is not JSON ({exc})") from exc
        if not isinstance(entry, dict) or "device" not in entry:
            raise DeviceError(f"{path}:{number}: a {COMPUTE_MARK.strip()} line without a device: {entry!r}")
        out.append(entry)
    return out
