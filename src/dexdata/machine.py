"""A one-line description of the machine, printed by every benchmark next to its numbers."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def describe(device: str = "cpu") -> str:
    """CPU model, cores, memory, GPU (when ``device`` is CUDA and one is there), library versions."""
    import torch

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    gpu = ""
    if str(device).startswith("cuda") and torch.cuda.is_available():
        gpu = f", GPU {torch.cuda.get_device_name()}"
    try:
        import warp as wp

        warp = f", warp {wp.__version__}"
    except ImportError:
        warp = ""
    return (f"{cpu}, {os.cpu_count()} cores, {mem:.0f} GiB{gpu}, Python {platform.python_version()}, "
            f"torch {torch.__version__}{warp}")
