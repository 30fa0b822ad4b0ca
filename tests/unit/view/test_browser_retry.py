"""dexdata.view.browser against a stand-in browser (DEXDATA_CHROMIUM: a shell script that answers
as Chromium's one-shot calls do, or hangs): a hung call is killed and made again in a fresh
profile; a screenshot written before the hang is kept; a browser that always hangs is an error
naming it. (The real Chromium calls are tests/unit/view/test_view_browser.py.)"""

from __future__ import annotations

import stat

import pytest

from dexdata.errors import DexdataError
from dexdata.view import browser

SCRIPT = """#!/bin/sh
# calls counted in $COUNT; $HANG_CALLS: how many first calls hang (after writing if $WRITE_FIRST)
n=$(cat "{count}" 2>/dev/null || echo 0); n=$((n + 1)); echo $n > "{count}"
for a in "$@"; do case "$a" in --user-data-dir=*) echo "${{a#--user-data-dir=}}" >> "{profiles}";; esac; done
for a in "$@"; do case "$a" in --screenshot=*) out="${{a#--screenshot=}}";; esac; done
if [ "$n" -le {hang_calls} ]; then
  if [ -n "$out" ] && [ "{write_first}" = 1 ]; then printf 'PNG' > "$out"; fi
  exec sleep 30
fi
if [ -n "$out" ]; then printf 'PNG' > "$out"; else echo '<html><body><div id="status" data-state="ok"></div></body></html>'; fi
"""


def _browser(tmp_path, monkeypatch, hang_calls: int, write_first: bool = False):
    exe = tmp_path / "chromium"
    exe.write_text(SCRIPT.format(count=tmp_path / "count", profiles=tmp_path / "profiles",
                                 hang_calls=hang_calls, write_first=int(write_first)))
    exe.chmod(exe.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv("DEXDATA_CHROMIUM", str(exe))
    return lambda: int((tmp_path / "count").read_text()), lambda: (tmp_path / "profiles").read_text().split()


def test_a_hung_call_is_made_again_in_a_fresh_profile(tmp_path, monkeypatch):
    calls, profiles = _browser(tmp_path, monkeypatch, hang_calls=1)
    png = browser.screenshot("http://127.0.0.1:1/x", tmp_path / "a.png", timeout_s=2)
    assert png.read_bytes() == b"PNG" and calls() == 2
    assert len(set(profiles())) == 2  # each call its own profile
    assert browser.page_status(browser.dump_dom("http://127.0.0.1:1/x", timeout_s=2)) == {"state": "ok"}
    assert calls() == 3


def test_a_screenshot_written_before_the_hang_is_kept(tmp_path, monkeypatch):
    calls, _ = _browser(tmp_path, monkeypatch, hang_calls=1, write_first=True)
    png = browser.screenshot("http://127.0.0.1:1/x", tmp_path / "a.png", timeout_s=2)
    assert png.read_bytes() == b"PNG" and calls() == 1


def test_a_stale_png_is_not_taken_for_a_new_screenshot(tmp_path, monkeypatch):
    calls, _ = _browser(tmp_path, monkeypatch, hang_calls=2)
    (tmp_path / "a.png").write_bytes(b"OLD")
    with pytest.raises(DexdataError, match="no answer within 2 s"):
        browser.screenshot("http://127.0.0.1:1/x", tmp_path / "a.png", timeout_s=2)
    assert calls() == 2 and not (tmp_path / "a.png").exists()


def test_a_browser_that_always_hangs_is_an_error_naming_it(tmp_path, monkeypatch):
    calls, _ = _browser(tmp_path, monkeypatch, hang_calls=5)
    with pytest.raises(browser.BrowserTimeout, match=r"chromium: no answer within 2 s \(--dump-dom"):
        browser.dump_dom("http://127.0.0.1:1/x", timeout_s=2)
    assert calls() == 2
