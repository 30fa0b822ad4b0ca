"""Headless Chromium (the Debian package ``chromium``) for the viewer's tests and pictures.

Two one-shot calls of the browser, no driver library: ``--dump-dom`` prints the page's DOM after a
virtual-time budget (the page's ``#status`` element carries its state: tests read it), and
``--screenshot`` writes a PNG. WebGL runs on SwiftShader (software), so no display or GPU is needed.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from html import unescape
from pathlib import Path

from dexdata.errors import DexdataError

CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "chrome")


def find_chromium() -> str | None:
    """``$DEXDATA_CHROMIUM`` or the first of ``CANDIDATES`` on PATH; None without one."""
    env = os.environ.get("DEXDATA_CHROMIUM")
    if env:
        return env if Path(env).is_file() else None
    for name in CANDIDATES:
        found = shutil.which(name)
        if found:
            return found
    return None


def _args(budget_ms: int, width: int, height: int, profile: str) -> list[str]:
    exe = find_chromium()
    if exe is None:
        raise DexdataError("no Chromium found (apt-get install chromium, or set DEXDATA_CHROMIUM): "
                           "environments/viewer.sh installs it")
    args = [exe, "--headless", "--disable-gpu-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
            "--ignore-gpu-blocklist", "--no-first-run", "--no-default-browser-check", "--disable-extensions",
            "--hide-scrollbars", "--mute-audio", f"--user-data-dir={profile}", f"--window-size={width},{height}",
            f"--virtual-time-budget={budget_ms}", "--run-all-compositor-stages-before-draw"]
    if os.geteuid() == 0:
        args.append("--no-sandbox")  # Chromium refuses to run as root with its sandbox
    return args


def _run(args: list[str], timeout_s: float) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(args, capture_output=True, text=True, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired as exc:
        raise DexdataError(f"{args[0]}: no answer within {timeout_s:.0f} s ({' '.join(args[-1:])})") from exc


def dump_dom(url: str, budget_ms: int = 4000, width: int = 1000, height: int = 700, timeout_s: float = 90) -> str:
    """The DOM of ``url`` after ``budget_ms`` of virtual time (timers run, network waits count)."""
    with tempfile.TemporaryDirectory(prefix="dexdata-chromium-") as profile:
        r = _run(_args(budget_ms, width, height, profile) + ["--dump-dom", url], timeout_s)
    if r.returncode != 0 or "<html" not in r.stdout:
        raise DexdataError(f"chromium --dump-dom {url}: exit {r.returncode}: {r.stderr.strip()[-800:]}")
    return r.stdout


def screenshot(url: str, out_png: Path, budget_ms: int = 4000, width: int = 1000, height: int = 700,
               timeout_s: float = 90) -> Path:
    """A PNG of ``url`` after ``budget_ms`` of virtual time."""
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="dexdata-chromium-") as profile:
        r = _run(_args(budget_ms, width, height, profile) + [f"--screenshot={out_png.resolve()}", url], timeout_s)
    if r.returncode != 0 or not out_png.is_file():
        raise DexdataError(f"chromium --screenshot {url}: exit {r.returncode}: {r.stderr.strip()[-800:]}")
    return out_png


def page_status(dom: str) -> dict[str, str]:
    """The ``data-*`` attributes of the page's ``#status`` element (state, frame, errors, ...)."""
    m = re.search(r'<div id="status"([^>]*)>', dom)
    if m is None:
        raise DexdataError("the page has no #status element (not the dexdata viewer?)")
    return {k: unescape(v) for k, v in re.findall(r'data-([a-z-]+)="([^"]*)"', m.group(1))}
