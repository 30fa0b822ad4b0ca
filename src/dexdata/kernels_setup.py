"""Set up warp explicitly: where compiled kernels are cached, and quiet start-up.

The DAG owns the kernel cache (``kernel_cache`` in the config, under the work folder by default),
so kernels compiled by one job are reused by the next and a clean rebuild starts clean. Call
:func:`init_warp` before the first kernel launch; it is safe to call more than once with the same
folder.
"""

from __future__ import annotations

from pathlib import Path


def _initialised(wp) -> bool:
    """Whether warp's runtime exists (its module moved from ``warp.context`` to ``warp._src.context``)."""
    for ctx in (getattr(wp, "context", None), getattr(getattr(wp, "_src", None), "context", None)):
        if ctx is not None and getattr(ctx, "runtime", None) is not None:
            return True
    return False


def init_warp(kernel_cache: str | Path | None, quiet: bool = True) -> None:
    """Point warp's kernel cache at ``kernel_cache`` (None: warp's default) and initialise it."""
    import warp as wp

    if kernel_cache is not None:
        path = Path(kernel_cache).resolve()
        path.mkdir(parents=True, exist_ok=True)
        if wp.config.kernel_cache_dir not in (None, str(path)) and _initialised(wp):
            # warp is already initialised with another folder; kernels still compile, cached there
            return
        wp.config.kernel_cache_dir = str(path)
    wp.config.quiet = quiet
    wp.init()
