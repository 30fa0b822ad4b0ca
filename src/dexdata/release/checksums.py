"""File digests of a release: each file's sha256, the content digest, and the top-level checksum file.

``SHA256SUMS`` (the ``sha256sum`` format: ``<hex>  <relative path>`` per line, sorted by path)
lists every file of the release but itself, ``meta/manifest.json`` included. The manifest lists
every other file's sha256 (``files_sha256``), so an edit of any metadata file (a manifest field
such as ``seed``, a count in ``meta/info.json``) shows as a digest that differs from one of the two
lists; ``sha256sum -c SHA256SUMS`` checks a release without dexdata. Without a signature an editor
who rewrites both lists consistently is not caught (docs/decisions.md).
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

from dexdata.errors import ReleaseError

CHECKSUMS = "SHA256SUMS"
_LINE = re.compile(r"^([0-9a-f]{64}) [ *](\S(?:.*\S)?)$")


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def content_digest(files: dict[str, str]) -> str:
    """sha256 over sorted ``relative path -> sha256`` of the content files."""
    h = hashlib.sha256()
    for rel in sorted(files):
        h.update(f"{rel}\0{files[rel]}\n".encode())
    return h.hexdigest()


def release_files(release: str | Path) -> list[str]:
    """Every file of a release folder (relative POSIX paths, sorted) but ``SHA256SUMS``."""
    release = Path(release)
    return sorted(p.relative_to(release).as_posix() for p in release.rglob("*")
                  if p.is_file() and p.name != CHECKSUMS)


def write_checksums(release: str | Path) -> dict[str, str]:
    """Write ``<release>/SHA256SUMS`` over every other file of the folder; returns what it lists."""
    release = Path(release)
    sums = {rel: sha256_file(release / rel) for rel in release_files(release)}
    (release / CHECKSUMS).write_text("".join(f"{digest}  {rel}\n" for rel, digest in sorted(sums.items())))
    return sums


def read_checksums(release: str | Path) -> dict[str, str]:
    """``relative path -> sha256`` of ``<release>/SHA256SUMS``; a missing file or a malformed line
    is a ReleaseError naming the file (and the line)."""
    path = Path(release) / CHECKSUMS
    if not path.is_file():
        raise ReleaseError(f"{path}: missing (the release's metadata files are not covered by a checksum; "
                           "a release written before dexdata wrote SHA256SUMS, or one whose file was removed)")
    out: dict[str, str] = {}
    for n, line in enumerate(path.read_text().splitlines(), 1):
        m = _LINE.match(line)
        if m is None or m.group(2) in out:
            raise ReleaseError(f"{path}:{n}: not a '<sha256>  <path>' line of a unique path: {line[:80]!r}")
        out[m.group(2)] = m.group(1)
    return out
