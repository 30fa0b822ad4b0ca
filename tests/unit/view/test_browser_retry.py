"""dexdata.view.browser against a stand-in browser (DEXDATA_CHROMIUM: a shell script that answers
as Chromium's one-shot calls do, or hangs, with a child process of its own as Chromium has): a hung
call with no answer is killed and made again in a fresh profile; a call that hangs after its
answer is whole (the PNG written to its IEND chunk, the DOM printed) is killed seconds later, with
its process group, and its answer kept; a half-written PNG is no answer; a browser that always
hangs is an error naming it. (The real Chromium calls are tests/unit/view/test_view_browser.py.)"""

from __future__ import annotations

import io
import stat
import time
from pathlib import Path

import pytest
from PIL import Image

from dexdata.errors import DexdataError
from dexdata.view import browser

SCRIPT = """#!/bin/sh
# calls counted in {count}; the first {hang_calls} calls hang (after answering if {answer_first} = 1;
# {answer_first} = half: half the PNG); a hanging call's own child records its pid in {children}
n=$(cat "{count}" 2>/dev/null || echo 0); n=$((n + 1)); echo $n > "{count}"
for a in "$@"; do case "$a" in --user-data-dir=*) echo "${{a#--user-data-dir=}}" >> "{profiles}";; esac; done
for a in "$@"; do case "$a" in --screenshot=*) out="${{a#--screenshot=}}";; esac; done
answer() {{
  if [ -z "$out" ]; then echo '<html><body><div id="status" data-state="ok"></div></body></html>';
  elif [ "$1" = half ]; then head -c 20 "{png}" > "$out"; else cat "{png}" > "$out"; fi
}}
if [ "$n" -le {hang_calls} ]; then
  if [ "{answer_first}" != 0 ]; then answer "{answer_first}"; fi
  sleep 30 & echo $! >> "{children}"
  exec sleep 30
fi
answer
"""


def _png_bytes() -> bytes:
    buf = io.BytesIO()
    Image.new("RGB", (4, 3), (90, 140, 220)).save(buf, format="PNG")
    return buf.getvalue()


def _browser(tmp_path, monkeypatch, hang_calls: int, answer_first: str = "0"):
    exe = tmp_path / "chromium"
    (tmp_path / "real.png").write_bytes(_png_bytes())
    exe.write_text(SCRIPT.format(count=tmp_path / "count", profiles=tmp_path / "profiles", png=tmp_path / "real.png",
                                 children=tmp_path / "children", hang_calls=hang_calls, answer_first=answer_first))
    exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("DEXDATA_CHROMIUM", str(exe))
    return lambda: int((tmp_path / "count").read_text()), lambda: (tmp_path / "profiles").read_text().split()


def _alive(pid: int) -> bool:
    """The process runs (a zombie, dead but not yet reaped by its new parent, does not)."""
    stat_file = Path(f"/proc/{pid}/stat")
    try:
        return stat_file.read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_a_hung_call_is_made_again_in_a_fresh_profile(tmp_path, monkeypatch):
    calls, profiles = _browser(tmp_path, monkeypatch, hang_calls=1)
    png = browser.screenshot("http://127.0.0.1:1/x", tmp_path / "a.png", timeout_s=2)
    assert png.read_bytes() == _png_bytes() and calls() == 2
    assert len(set(profiles())) == 2  # each call its own profile
    assert browser.page_status(browser.dump_dom("http://127.0.0.1:1/x", timeout_s=2)) == {"state": "ok"}
    assert calls() == 3


def test_a_first_call_with_no_answer_is_cut_at_the_first_limit_and_the_retry_gets_the_whole_limit(tmp_path, monkeypatch):
    calls, profiles = _browser(tmp_path, monkeypatch, hang_calls=1)
    start = time.monotonic()
    png = browser.screenshot("http://127.0.0.1:1/x", tmp_path / "a.png", timeout_s=60, first_timeout_s=1)
    elapsed = time.monotonic() - start
    assert png.read_bytes() == _png_bytes() and calls() == 2 and len(set(profiles())) == 2
    assert 1 <= elapsed < 11, elapsed  # the hung first call was cut at 1 s, not at the 60 s limit
    (tmp_path / "b").mkdir()
    calls, _ = _browser(tmp_path / "b", monkeypatch, hang_calls=5)  # always hangs
    start = time.monotonic()
    with pytest.raises(browser.BrowserTimeout, match=r"no answer within 3 s \(--dump-dom"):
        browser.dump_dom("http://127.0.0.1:1/x", timeout_s=3, first_timeout_s=1)  # the last call: 3 s
    assert calls() == 2 and 4 <= time.monotonic() - start < 14


def test_a_screenshot_written_before_the_hang_is_kept_and_the_browser_killed_seconds_later(tmp_path, monkeypatch):
    calls, _ = _browser(tmp_path, monkeypatch, hang_calls=1, answer_first="1")
    start = time.monotonic()
    png = browser.screenshot("http://127.0.0.1:1/x", tmp_path / "a.png", timeout_s=60)
    elapsed = time.monotonic() - start
    assert png.read_bytes() == _png_bytes() and calls() == 1
    assert browser.EXIT_GRACE_S <= elapsed < browser.EXIT_GRACE_S + 10, elapsed  # not the 60 s limit
    children = [int(p) for p in (tmp_path / "children").read_text().split()]
    assert len(children) == 1 and not _alive(children[0])  # the browser's whole process group is gone


def test_a_dom_printed_before_the_hang_is_kept(tmp_path, monkeypatch):
    calls, _ = _browser(tmp_path, monkeypatch, hang_calls=1, answer_first="1")
    start = time.monotonic()
    dom = browser.dump_dom("http://127.0.0.1:1/x", timeout_s=60)
    assert time.monotonic() - start < browser.EXIT_GRACE_S + 10 and calls() == 1
    assert browser.page_status(dom) == {"state": "ok"}


def test_a_half_written_png_is_no_answer(tmp_path, monkeypatch):
    calls, _ = _browser(tmp_path, monkeypatch, hang_calls=2, answer_first="half")
    with pytest.raises(browser.BrowserTimeout, match=r"no answer within 2 s \(--screenshot="):
        browser.screenshot("http://127.0.0.1:1/x", tmp_path / "a.png", timeout_s=2)
    assert calls() == 2
    assert not any(_alive(int(p)) for p in (tmp_path / "children").read_text().split())


def test_a_stale_png_is_not_taken_for_a_new_screenshot(tmp_path, monkeypatch):
    calls, _ = _browser(tmp_path, monkeypatch, hang_calls=2)
    (tmp_path / "a.png").write_bytes(_png_bytes())
    with pytest.raises(DexdataError, match="no answer within 2 s"):
        browser.screenshot("http://127.0.0.1:1/x", tmp_path / "a.png", timeout_s=2)
    assert calls() == 2 and not (tmp_path / "a.png").exists()


def test_a_browser_that_always_hangs_is_an_error_naming_it(tmp_path, monkeypatch):
    calls, _ = _browser(tmp_path, monkeypatch, hang_calls=5)
    with pytest.raises(browser.BrowserTimeout, match=r"chromium: no answer within 2 s \(--dump-dom"):
        browser.dump_dom("http://127.0.0.1:1/x", timeout_s=2)
    assert calls() == 2
