"""Headless Chromium (the Debian package ``chromium``) for the viewer's tests and pictures.

Two one-shot calls of the browser, no driver library: ``--dump-dom`` prints the page's DOM after a
virtual-time budget (the page's ``#status`` element carries its state: tests read it), and
``--screenshot`` writes a PNG. WebGL runs on SwiftShader (software), so no display or GPU is needed.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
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


PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"  # a PNG's last chunk (IEND, empty, its CRC): the file is whole
EXIT_GRACE_S = 3.0  # once the answer is whole, how long the browser may take to exit before it is killed
POLL_S = 0.1
FIRST_CALL_LIMIT_S = 30.0  # a first call with no answer by then is made again (an answer takes 3-20 s, loaded)


def _kill_group(proc: subprocess.Popen) -> None:
    """SIGKILL the browser's process group (its GPU, renderer and zygote processes too), then reap it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()


def _run(args: list[str], timeout_s: float, answered=None, grace_s: float = EXIT_GRACE_S) -> subprocess.CompletedProcess:
    """Run the browser in a process group of its own, its output in files (no pipe a left-over child
    could hold open). It exits by itself: its CompletedProcess. ``answered(stdout)`` true (the DOM
    printed, the PNG written whole) and the browser still running ``grace_s`` later: its group is
    killed and the call counts as done (returncode 0). No exit and no answer within ``timeout_s``:
    the group is killed, BrowserTimeout."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(args, stdout=out, stderr=err, stdin=subprocess.DEVNULL, start_new_session=True)
        start = time.monotonic()
        answered_at = None
        try:
            while True:
                rc = proc.poll()
                now = time.monotonic()
                if rc is None and answered is not None and answered_at is None:
                    out.seek(0)
                    if answered(out.read().decode(errors="replace")):
                        answered_at = now
                if rc is not None or (answered_at is not None and now - answered_at >= grace_s):
                    break
                if answered_at is None and now - start >= timeout_s:
                    raise BrowserTimeout(f"{args[0]}: no answer within {timeout_s:.0f} s ({' '.join(args[-2:])})")
                time.sleep(POLL_S)
        finally:
            _kill_group(proc)  # also after a normal exit: no browser process outlives the call
        out.seek(0)
        err.seek(0)
        return subprocess.CompletedProcess(args, 0 if rc is None else rc, out.read().decode(errors="replace"),
                                           err.read().decode(errors="replace"))


def _run_fresh(extra: list[str], budget_ms: int, width: int, height: int, timeout_s: float,
               attempts: int = 2, answered=None, first_timeout_s: float = FIRST_CALL_LIMIT_S) -> subprocess.CompletedProcess:
    """One call of the browser with ``extra`` arguments in a fresh profile (see :func:`_run`). Headless
    Chromium now and then never exits after its virtual-time budget (seen in full test runs, the same
    page answering in 1 s alone): once its answer is whole (``answered``) it is killed
    EXIT_GRACE_S later; a call that hangs with no answer is killed at its limit and made again, up
    to ``attempts`` calls, each in a new profile; the last call's BrowserTimeout otherwise. Every call
    but the last is limited to ``min(first_timeout_s, timeout_s)`` (a hang before the answer then
    costs ~30 s, not the whole ``timeout_s``), the last one to ``timeout_s``."""
    for attempt in range(attempts):
        with tempfile.TemporaryDirectory(prefix="dexdata-chromium-") as profile:
            try:
                limit_s = timeout_s if attempt == attempts - 1 else min(first_timeout_s, timeout_s)
                return _run(_args(budget_ms, width, height, profile) + extra, limit_s, answered)
            except BrowserTimeout:
                if attempt == attempts - 1:
                    raise
    raise AssertionError("unreachable")


def _dom_answered(stdout: str) -> bool:
    return "</html>" in stdout


def dump_dom(url: str, budget_ms: int = 4000, width: int = 1000, height: int = 700, timeout_s: float = 90,
             first_timeout_s: float = FIRST_CALL_LIMIT_S) -> str:
    """The DOM of ``url`` after ``budget_ms`` of virtual time (timers run, network waits count)."""
    r = _run_fresh(["--dump-dom", url], budget_ms, width, height, timeout_s, answered=_dom_answered,
                   first_timeout_s=first_timeout_s)
    if r.returncode != 0 or "<html" not in r.stdout:
        raise DexdataError(f"chromium --dump-dom {url}: exit {r.returncode}: {r.stderr.strip()[-800:]}")
    return r.stdout


def _png_whole(png: Path) -> bool:
    """``png`` is written to its end (its last bytes are the IEND chunk)."""
    try:
        with png.open("rb") as f:
            f.seek(0, os.SEEK_END)
            if f.tell() < len(PNG_END):
                return False
            f.seek(-len(PNG_END), os.SEEK_END)
            return f.read() == PNG_END
    except FileNotFoundError:
        return False


def screenshot(url: str, out_png: Path, budget_ms: int = 4000, width: int = 1000, height: int = 700,
               timeout_s: float = 90, first_timeout_s: float = FIRST_CALL_LIMIT_S) -> Path:
    """A PNG of ``url`` after ``budget_ms`` of virtual time."""
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    out_png.unlink(missing_ok=True)
    r = _run_fresh([f"--screenshot={out_png.resolve()}", url], budget_ms, width, height, timeout_s,
                   answered=lambda _stdout: _png_whole(out_png), first_timeout_s=first_timeout_s)
    if r.returncode != 0 or not out_png.is_file():
        raise DexdataError(f"chromium --screenshot {url}: exit {r.returncode}: {r.stderr.strip()[-800:]}")
    return out_png


def page_status(dom: str) -> dict[str, str]:
    """The ``data-*`` attributes of the page's ``#status`` element (state, frame, errors, ...)."""
    m = re.search(r'<div id="status"([^>]*)>', dom)
    if m is None:
        raise DexdataError("the page has no #status element (not the dexdata viewer?)")
    return {k: unescape(v) for k, v in re.findall(r'data-([a-z-]+)="([^"]*)"', m.group(1))}
