"""Verified reading of a release (dexdata.release.verify): load_release, `dexdata info` and
`dexdata verify` against tampering: a flipped byte in a part file, an extra unlisted part file, a
missing part file, an edited count in meta/info.json, an edited manifest field, a removed
SHA256SUMS; and the format version check."""

from __future__ import annotations

import json
import logging
import shutil
import subprocess
from pathlib import Path

import pytest

from _release_inputs import build, make_inputs
from dexdata.cli import main
from dexdata.release import load_release, verify_release
from dexdata.release.checksums import CHECKSUMS, content_digest, read_checksums, sha256_file, write_checksums
from dexdata.release.schema import check_format_version
from dexdata.release.stage import ReleaseError


@pytest.fixture
def rel(tmp_path) -> Path:
    return Path(build(tmp_path, make_inputs(tmp_path))["path"])


def _flip(path: Path, at: int | None = None) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2 if at is None else at] ^= 0x01
    path.write_bytes(bytes(data))


def _edit_json(path: Path, **changes) -> None:
    doc = json.loads(path.read_text())
    for key, value in changes.items():
        *parents, last = key.split(".")
        d = doc
        for k in parents:
            d = d[k]
        d[last] = value
    path.write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")


def test_a_clean_release_loads_and_matches_sha256sum(rel):
    assert verify_release(rel) == []
    assert load_release(rel, hand="inspire").count_rows() == 8
    sums = read_checksums(rel)
    assert "meta/manifest.json" in sums and CHECKSUMS not in sums
    if shutil.which("sha256sum"):  # the file is sha256sum's format
        done = subprocess.run(["sha256sum", "--quiet", "-c", CHECKSUMS], cwd=rel, capture_output=True, text=True)
        assert done.returncode == 0, done.stdout + done.stderr


def test_load_release_refuses_a_flipped_byte_naming_the_file(rel):
    part = rel / "data" / "lift" / "inspire" / "part-00000.parquet"
    _flip(part)
    with pytest.raises(ReleaseError, match=rf"{part}: sha256 differs from the manifest"):
        load_release(rel, hand="inspire")
    with pytest.raises(ReleaseError, match=rf"{part}: sha256 differs"):
        load_release(rel)
    # what it does not read is not in its way: the other hand loads
    assert load_release(rel, hand="ability").count_rows() == 6


def test_load_release_refuses_an_unlisted_or_missing_part(rel):
    folder = rel / "data" / "lift" / "inspire"
    extra = folder / "part-00001.parquet"
    shutil.copyfile(folder / "part-00000.parquet", extra)
    assert load_release(rel, hand="inspire", verify=False).count_rows() == 16  # the defect: duplicated rows
    with pytest.raises(ReleaseError, match=rf"{extra}: not listed in the manifest"):
        load_release(rel, hand="inspire")
    with pytest.raises(ReleaseError, match=rf"{extra}: not listed in the manifest"):
        load_release(rel, task="lift")
    assert any(f"{extra}: not listed" in p for p in verify_release(rel))
    extra.unlink()
    (folder / "part-00000.parquet").unlink()
    with pytest.raises(ReleaseError, match=rf"{folder / 'part-00000.parquet'}: listed in the manifest but missing"):
        load_release(rel, hand="inspire")


def test_an_edited_info_count_is_caught_by_info_load_and_verify(rel, capsys):
    info = rel / "meta" / "info.json"
    _edit_json(info, **{"counts.total": 28, "counts.by_task_hand": {"lift/ability": 12, "lift/inspire": 16}})
    assert main(["info", str(rel)]) == 1
    captured = capsys.readouterr()
    assert f"warning: {info}: sha256 differs from the manifest" in captured.err
    assert "28 demonstrations" in captured.out  # still printed, under the warning
    assert main(["info", "--no-verify", str(rel)]) == 0
    capsys.readouterr()
    with pytest.raises(ReleaseError, match=rf"{info}: sha256 differs"):
        load_release(rel, hand="ability")
    assert any(f"{info}: counts.total is 28, the data files hold 14 rows" in p for p in verify_release(rel))
    # checksums rewritten to match the edit: the data files' row counts still disagree
    manifest = rel / "meta" / "manifest.json"
    doc = json.loads(manifest.read_text())
    doc["files_sha256"]["meta/info.json"] = sha256_file(info)
    doc["content_sha256"] = content_digest({k: v for k, v in doc["files_sha256"].items()
                                            if k not in ("README.md", "croissant.json", "report.html")})
    manifest.write_text(json.dumps(doc))
    write_checksums(rel)
    assert main(["info", str(rel)]) == 1
    err = capsys.readouterr().err
    assert f"{info}: counts.by_task_hand['lift/inspire'] is 16, the data files hold 8 rows" in err


def test_an_edited_manifest_fails_verify_and_load(rel, capsys):
    manifest = rel / "meta" / "manifest.json"
    _edit_json(manifest, seed=1)
    problems = verify_release(rel)
    assert f"{manifest}: sha256 differs from {CHECKSUMS} (the manifest was edited)" in problems
    assert main(["verify", str(rel)]) == 1
    assert "the manifest was edited" in capsys.readouterr().out
    with pytest.raises(ReleaseError, match="the manifest was edited"):
        load_release(rel, hand="inspire")
    assert load_release(rel, hand="inspire", verify=False).count_rows() == 8  # the escape hatch


def test_a_removed_checksum_file_or_a_stale_entry_is_caught(rel):
    sums = rel / CHECKSUMS
    text = sums.read_text()
    sums.unlink()
    assert any(f"{sums}: missing" in p for p in verify_release(rel))
    with pytest.raises(ReleaseError, match=f"{sums}: missing"):
        load_release(rel, hand="inspire")
    sums.write_text(text.replace("data/lift/inspire/part-00000.parquet", "data/lift/inspire/part-00009.parquet"))
    problems = verify_release(rel)
    assert any("part-00009.parquet: the manifest and SHA256SUMS disagree" in p for p in problems)
    sums.write_text("not a checksum line\n")
    with pytest.raises(ReleaseError, match=rf"{sums}:1: not a '<sha256>  <path>' line"):
        load_release(rel)


@pytest.mark.parametrize("version, error", [
    ("3.0", r"release format 3.0 is newer than this dexdata reads \(1.x, 2.x, up to 2.1\): upgrade dexdata"),
    ("0.9", r"release format 0.9 is older than this dexdata reads"),
    ("one", r"format_version 'one' is not MAJOR.MINOR"),
])
def test_another_major_format_is_refused_first(rel, version, error, capsys):
    info = rel / "meta" / "info.json"
    _edit_json(info, format_version=version)
    with pytest.raises(ReleaseError, match=rf"{info}: {error}"):
        load_release(rel, verify=False)
    assert main(["info", "--no-verify", str(rel)]) == 1
    assert f"error: {info}: " in capsys.readouterr().err


def test_a_newer_minor_format_is_read_with_a_warning(caplog):
    with caplog.at_level(logging.WARNING, logger="dexdata.release.schema"):
        assert check_format_version("1.7", "x/meta/info.json") == (1, 7)
        assert check_format_version("2.4", "x/meta/info.json") == (2, 4)
    assert "release format 1.7 is newer than this dexdata knows (1.1)" in caplog.text
    assert "release format 2.4 is newer than this dexdata knows (2.1)" in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="dexdata.release.schema"):
        for version in ("1.0", "1.1", "2.0", "2.1"):  # 1.x frame-major and 2.x joint-major, in full
            assert check_format_version(version, "x") == tuple(int(v) for v in version.split("."))
    assert caplog.text == ""
