"""Viewer benchmark: opening a release of N demonstrations and loading one demonstration.

    python benchmarks/viewer.py --release data/releases/dexdata-default/0.1.0 --demos 100000

A synthetic release of ``--demos`` demonstrations is written beside a temporary folder: the given
release's rows resampled per task and hand in its proportions (``benchmarks/release.py``'s
``synthetic``: each copy moved by one offset per DoF), written by the release writer
(``dexdata.release.stage.write_parts``, 4096-row groups, 100,000-row files) with the release's
meta/ files (its manifest's content digest replaced, so the index cache is the benchmark's own).
The meshes come from the given release's work folder. Measured: the first open (index built from
the small columns and cached), a second open (the cached index), then ``--loads`` demonstrations
drawn at random, each loaded cold (first time its hand and object meshes are needed: GLB written)
or warm, in process (``Viewer.scene``: index lookup, one row group read, forward kinematics of
every frame; the hands' meshes are loaded before, as ``dexdata view`` does, so cold means a new
object) and through the HTTP server (``GET /api/demo``, JSON included).
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from release import release_tables, synthetic  # noqa: E402

from dexdata.machine import describe as machine  # noqa: E402
from dexdata.release.stage import write_parts  # noqa: E402
from dexdata.view.app import open_viewer, preload_hands  # noqa: E402
from dexdata.view.scene import work_folder  # noqa: E402
from dexdata.view.server import make_server  # noqa: E402


def synthetic_release(release: Path, out: Path, demos: int, seed: int) -> Path:
    real = release_tables(release)
    total = sum(t.num_rows for t in real.values())
    rng = np.random.default_rng(seed)
    for (task, hand), t in sorted(real.items()):
        write_parts(synthetic(t, max(1, round(demos * t.num_rows / total)), rng), out / "data" / task / hand,
                    4096, 100_000)
    (out / "meta").mkdir(parents=True)
    shutil.copyfile(release / "meta" / "info.json", out / "meta" / "info.json")
    manifest = json.loads((release / "meta" / "manifest.json").read_text())
    manifest["content_sha256"] = f"synthetic-{demos}-{seed}"
    (out / "meta" / "manifest.json").write_text(json.dumps(manifest))
    return out


def _stats(xs: list[float]) -> str:
    xs = sorted(xs)
    return (f"median {statistics.median(xs) * 1e3:7.1f} ms  p95 {xs[int(0.95 * (len(xs) - 1))] * 1e3:7.1f} ms  "
            f"max {xs[-1] * 1e3:7.1f} ms  (n={len(xs)})")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--release", type=Path, required=True, help="a published release with its work folder")
    p.add_argument("--demos", type=int, default=100_000)
    p.add_argument("--loads", type=int, default=40)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    print(f"machine: {machine()}")
    work = work_folder(args.release, json.loads((args.release / "meta" / "manifest.json").read_text()))
    with tempfile.TemporaryDirectory(prefix="dexdata-bench-viewer-") as d:
        d = Path(d)
        t0 = time.perf_counter()
        rel = synthetic_release(args.release, d / "release", args.demos, args.seed)
        size = sum(f.stat().st_size for f in rel.rglob("*.parquet"))
        print(f"synthetic release: {args.demos} demonstrations from {args.release}, {size / 1e6:.0f} MB of Parquet, "
              f"written in {time.perf_counter() - t0:.1f} s; meshes from {work}")
        t0 = time.perf_counter()
        viewer = open_viewer(rel, work=work, cache_dir=d / "cache")
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        viewer = open_viewer(rel, work=work, cache_dir=d / "cache")
        again = time.perf_counter() - t0
        print(f"open, index built: {first:.2f} s ({viewer.release.num_demos} rows); open, cached index: {again:.2f} s")
        t0 = time.perf_counter()
        preload_hands(viewer)
        print(f"hand meshes loaded before serving (dexdata view does this): {time.perf_counter() - t0:.2f} s")
        ids = viewer.release.index.column("demo_id").to_pylist()
        rng = np.random.default_rng(args.seed + 1)
        picks = [ids[i] for i in rng.choice(len(ids), args.loads, replace=False)]
        cold, warm = [], []
        for demo_id in picks:
            hits = viewer.hand.cache_info().hits + viewer.object.cache_info().hits
            t0 = time.perf_counter()
            viewer.scene(demo_id)
            dt = time.perf_counter() - t0
            new_assets = viewer.hand.cache_info().hits + viewer.object.cache_info().hits - hits < 2
            (cold if new_assets else warm).append(dt)
        print(f"load one demonstration in process, warm meshes: {_stats(warm)}")
        if cold:
            print(f"load one demonstration in process, object mesh loaded first: {_stats(cold)}")
        server = make_server(viewer, 0)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        base = f"http://127.0.0.1:{server.server_address[1]}"
        http = []
        for demo_id in [ids[i] for i in rng.choice(len(ids), args.loads, replace=False)]:
            t0 = time.perf_counter()
            body = urllib.request.urlopen(f"{base}/api/demo?id={urllib.request.quote(demo_id)}").read()
            http.append(time.perf_counter() - t0)
        print(f"GET /api/demo (HTTP, JSON of {len(body) / 1e3:.0f} kB): {_stats(http)}")
        t0 = time.perf_counter()
        listing = json.load(urllib.request.urlopen(f"{base}/api/demos?hand=inspire&split=test"))
        print(f"GET /api/demos filtered (hand, split; {listing['total']} matches): "
              f"{(time.perf_counter() - t0) * 1e3:.0f} ms")
        server.shutdown()
        server.server_close()


if __name__ == "__main__":
    main()
