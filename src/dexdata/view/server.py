"""``dexdata view <release>``: a local HTTP server (standard library, no internet) for the page.

Routes (all GET): ``/`` the page; ``/viewer.js`` the three.js bundle (environments/viewer.sh builds
it); ``/api/release`` name, version, counts; ``/api/demos?task=&hand=&object_id=&split=&round=&outcome=&offset=&limit=``
a page of the index; ``/api/demo?id=<demo_id>`` one demonstration's scene (dexdata.view.scene);
``/mesh/hand/<hand>.glb``, ``/mesh/object/<task>/<object_id>.glb`` the meshes. An error is a JSON
``{"error": ...}`` with status 4xx/5xx that names the file; the page shows it.
"""

from __future__ import annotations

import json
import logging
import threading
from functools import lru_cache
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlparse

from dexdata.errors import DexdataError
from dexdata.view.index import FILTER_COLUMNS, Release, list_demos, read_demo
from dexdata.view.scene import HandAsset, ObjectAsset, demo_scene, load_hand_asset, load_object_asset

log = logging.getLogger(__name__)

WEB_DIR = Path(__file__).resolve().parent / "web"
BUNDLE = WEB_DIR / "dist" / "viewer.js"
PAGE = WEB_DIR / "index.html"


def bundle_path() -> Path:
    """The built three.js bundle; an error naming the build step when it is missing."""
    if not BUNDLE.is_file():
        raise DexdataError(f"{BUNDLE}: the viewer's three.js bundle is not built: run bash environments/viewer.sh")
    return BUNDLE


def page_html(mode: str, title: str) -> str:
    html = PAGE.read_text()
    return html.replace("{{MODE}}", mode).replace("{{TITLE}}", title)


class Viewer:
    """What the server answers, cached per hand and object (meshes are loaded once)."""

    def __init__(self, release: Release, work: Path):
        self.release = release
        self.work = work
        self._lock = threading.Lock()
        self.hand = lru_cache(maxsize=16)(self._hand)
        self.object = lru_cache(maxsize=256)(self._object)

    def _hand(self, hand: str) -> HandAsset:
        return load_hand_asset(self.work, hand)

    def _object(self, task: str, object_id: str) -> ObjectAsset:
        return load_object_asset(self.work, task, object_id)

    def release_json(self) -> dict[str, Any]:
        m = self.release.manifest
        return {"name": m.get("name"), "version": m.get("version"), "path": str(self.release.path),
                "num_demos": self.release.num_demos, "counts": self.release.info.get("counts"),
                "format_version": self.release.info.get("format_version"), "work": str(self.work)}

    def scene(self, demo_id: str) -> dict[str, Any]:
        d = read_demo(self.release, demo_id)
        row = d["row"]
        with self._lock:
            hand = self.hand(row["hand"])
            obj = self.object(row["task"], row["object_id"])
        return demo_scene(row, d["meta"], hand, obj)


def _handler(viewer: Viewer):
    class Handler(BaseHTTPRequestHandler):
        def log_message(self, fmt, *args):  # noqa: D401 (quiet: one line per error only)
            log.debug(fmt, *args)

        def _send(self, status: int, body: bytes, ctype: str) -> None:
            self.send_response(status)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def _json(self, status: int, obj: Any) -> None:
            self._send(status, json.dumps(obj, allow_nan=False).encode(), "application/json")

        def do_GET(self):  # noqa: N802
            url = urlparse(self.path)
            q = {k: v[0] for k, v in parse_qs(url.query).items()}
            p = unquote(url.path)
            try:
                if p in ("/", "/index.html"):
                    self._send(200, page_html("server", str(viewer.release.path)).encode(), "text/html; charset=utf-8")
                elif p == "/viewer.js":
                    self._send(200, bundle_path().read_bytes(), "text/javascript")
                elif p == "/api/release":
                    self._json(200, viewer.release_json())
                elif p == "/api/demos":
                    filters = {k: q[k] for k in FILTER_COLUMNS if k in q}
                    self._json(200, list_demos(viewer.release, filters, int(q.get("offset", 0)),
                                               min(int(q.get("limit", 200)), 1000)))
                elif p == "/api/demo":
                    self._json(200, viewer.scene(q.get("id", "")))
                elif p.startswith("/mesh/hand/") and p.endswith(".glb"):
                    self._send(200, viewer.hand(p[len("/mesh/hand/"):-4]).glb, "model/gltf-binary")
                elif p.startswith("/mesh/object/") and p.endswith(".glb"):
                    task, _, obj = p[len("/mesh/object/"):-4].partition("/")
                    self._send(200, viewer.object(task, obj).glb, "model/gltf-binary")
                else:
                    self._json(404, {"error": f"no such page {p}"})
            except KeyError as exc:
                self._json(404, {"error": str(exc.args[0] if exc.args else exc)})
            except (DexdataError, ValueError, OSError) as exc:
                log.error("%s: %s", p, exc)
                self._json(500, {"error": str(exc)})
            except Exception as exc:  # noqa: BLE001 (the page shows every failure, never a blank page)
                log.exception("%s", p)
                self._json(500, {"error": f"{p}: internal error {type(exc).__name__}: {exc}"})

    return Handler


def make_server(viewer: Viewer, port: int = 8765, host: str = "127.0.0.1") -> ThreadingHTTPServer:
    """A server bound to ``host:port`` (port 0: any free port); call ``serve_forever``."""
    return ThreadingHTTPServer((host, port), _handler(viewer))
