"""What ``dexdata view`` runs: open the release, find its work folder, then serve or export."""

from __future__ import annotations

import sys
from pathlib import Path

from dexdata.errors import DexdataError, ReleaseError
from dexdata.view.export import export_static
from dexdata.view.index import open_release
from dexdata.view.scene import work_folder
from dexdata.view.server import Viewer, bundle_path, make_server


def open_viewer(release: Path, work: Path | None = None, cache_dir: Path | None = None) -> Viewer:
    """The release opened (format checked, index loaded or built) and its work folder checked."""
    rel = open_release(release, cache_dir)
    folder = Path(work) if work is not None else work_folder(rel.path, rel.manifest)
    if not (folder / "assets").is_dir():
        raise ReleaseError(f"{folder}: the release's work folder (meshes under assets/) is not there: "
                           f"pass --work <work folder>")
    return Viewer(rel, folder)


def preload_hands(viewer: Viewer) -> None:
    """Load every hand's meshes before serving (a few per release), so the first demonstration of a
    hand loads as fast as the next; a hand that fails is reported here and again in the page."""
    hands = sorted(set(viewer.release.index.column("hand").to_pylist())) if viewer.release.num_demos else []
    for hand in hands:
        try:
            viewer.hand(hand)
        except DexdataError as exc:
            print(f"warning: {exc}", file=sys.stderr)


def run(release: Path, port: int = 8765, host: str = "127.0.0.1", static_out: Path | None = None,
        sample: int = 20, seed: int = 0, work: Path | None = None, overwrite: bool = False) -> int:
    bundle_path()  # fail before any work when the page cannot be served
    viewer = open_viewer(release, work)
    if static_out is not None:
        s = export_static(viewer, static_out, sample, seed, overwrite)
        print(f"{s['out']}: static viewer of {s['demos']} demonstrations ({', '.join(s['hands']) or 'no hand'}), "
              f"open {s['out']}/index.html through any web server (e.g. python -m http.server -d {s['out']})")
        return 0
    preload_hands(viewer)
    server = make_server(viewer, port, host)
    h, p = server.server_address[:2]
    print(f"dexdata view: {viewer.release.path} ({viewer.release.num_demos} demonstrations) at http://{h}:{p}/ "
          f"(Ctrl-C stops)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        print("stopped", file=sys.stderr)
    finally:
        server.server_close()
    return 0
