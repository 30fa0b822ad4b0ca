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


class BrowserTimeout(DexdataError):
    """Chromium gave no answer within its time limit (a hung headless browser)."""


def _run(args: list[str], timeout_s: float) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(args, capture_output=True, text=True, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired as exc:
        raise BrowserTimeout(f"{args[0]}: no answer within {timeout_s:.0f} s ({' '.join(args[-2:])})") from exc


def _run_fresh(extra: list[str], budget_ms: int, width: int, height: int, timeout_s: float,
               attempts: int = 2, done=None) -> subprocess.CompletedProcess | None:
    """One call of the browser with ``extra`` arguments in a fresh profile; a call that hangs (headless
    Chromium now and then never exits after its virtual-time budget: seen once in a full test run, the
    same page answering in 1 s alone) is killed and made again, up to ``attempts`` calls, each in a new
    profile. ``done()`` true after a hung call (e.g. the screenshot was written before the hang) ends
    it with None. The last call's BrowserTimeout otherwise."""
    for attempt in range(attempts):
        with tempfile.TemporaryDirectory(prefix="dexdata-chromium-") as profile:
            try:
                return _run(_args(budget_ms, width, height, profile) + extra, timeout_s)
            except BrowserTimeout:
                if done is not None and done():
                    return None
                if attempt == attempts - 1:
                    raise
    raise AssertionError("unreachable")


def dump_dom(url: str, budget_ms: int = 4000, width: int = 1000, height: int = 700, timeout_s: float = 90) -> str:
    """The DOM of ``url`` after ``budget_ms`` of virtual time (timers run, network waits count)."""
    r = _run_fresh(["--dump-dom", url], budget_ms, width, height, timeout_s)
    if r.returncode != 0 or "<html" not in r.stdout:
        raise DexdataError(f"chromium --dump-dom {url}: exit {r.returncode}: {r.stderr.strip()[-800:]}")
    return r.stdout


def screenshot(url: str, out_png: Path, budget_ms: int = 4000, width: int = 1000, height: int = 700,
               timeout_s: float = 90) -> Path:
    """A PNG of ``url`` after ``budget_ms`` of virtual time."""
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    out_png.unlink(missing_ok=True)
    r = _run_fresh([f"--screenshot={out_png.resolve()}", url], budget_ms, width, height, timeout_s,
                   done=lambda: out_png.is_file() and out_png.stat().st_size > 0)
    if r is None:  # written, then the browser hung on its way out
        return out_png
    if r.returncode != 0 or not out_png.is_file():
        raise DexdataError(f"chromium --screenshot {url}: exit {r.returncode}: {r.stderr.strip()[-800:]}")
    return out_png


def page_status(dom: str) -> dict[str, str]:
    """The ``data-*`` attributes of the page's ``#status`` element (state, frame, errors, ...)."""
    m = re.search(r'<div id="status"([^>]*)>', dom)
    if m is None:
        raise DexdataError("the page has no #status element (not the dexdata viewer?)")
    return {k: unescape(v) for k, v in re.findall(r'data-([a-z-]+)="([^"]*)"', m.group(1))}
