"""Job-cost benchmark: wall time and peak memory of the asset stage's heavy jobs against their input.

    python benchmarks/job_cost.py [--subdivisions 3 4 5 6] [--config config/ci.yaml]
    python benchmarks/job_cost.py --work data/work [--config ...]


Scan-like test objects (icospheres with low-frequency lobes and high-frequency roughness, closed
and manifold, so repair keeps them as they are) of 1,280 to 81,920 faces are written as STL files;
each goes through the real ``prepare_object`` and ``decompose_object`` (CoACD with the config's
settings), every step in a subprocess of its own so its peak RSS is its own. Prints the table with
the machine, and the least-squares fit that :mod:`dexdata.resources` uses (seconds and MB per
input MB for prepare, per prepared face for CoACD). docs/benchmarks.md has the measured numbers.

``--work DIR`` fits every modelled rule instead from a built work folder: each job's Snakemake
benchmark file (``benchmarks/<stage>/<rule>/<key>.tsv``: wall seconds, peak RSS) against its
units as :mod:`dexdata.resources` counts them, so a cluster user recalibrates :data:`COSTS` from
a run on their own nodes.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import trimesh

from dexdata.config import load_config
from dexdata.machine import describe as machine

_STEP = textwrap.dedent("""
    import json, resource, sys, time
    from pathlib import Path
    from dexdata.assets import stage
    from dexdata.objects.sources import ObjectSpec
    step, src, work, cfg = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3]), json.loads(sys.argv[4])
    t0 = time.perf_counter()
    if step == "prepare":
        spec = ObjectSpec(object_id="bench-" + src.stem, source_type="mesh_dir", source=str(src), files=(str(src),))
        out = stage.prepare_object(spec, cfg["repair"], work / "prepared")
    else:
        out = stage.decompose_object(work / "prepared", cfg["coacd"], 0, work / "coacd")
    seconds = time.perf_counter() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps({"seconds": seconds, "peak_mb": peak_mb, "status": out.get("status"),
                      "num_faces": out.get("num_faces"), "num_parts": out.get("num_parts")}))
""")


def scan_like(subdivisions: int, seed: int = 0) -> trimesh.Trimesh:
    """A closed, manifold, scan-like blob: an icosphere with random lobes and roughness."""
    rng = np.random.default_rng(seed)
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=0.05)
    v = mesh.vertices / 0.05
    r = np.ones(len(v))
    for _ in range(6):  # lobes
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        r += 0.25 * np.clip(v @ axis, 0.0, None) ** 4
    r += 0.01 * rng.normal(size=len(v))  # scanner noise
    return trimesh.Trimesh(v * r[:, None] * 0.05, mesh.faces, process=False)


def run_step(step: str, src: Path, work: Path, cfg: dict) -> dict:
    out = subprocess.run([sys.executable, "-c", _STEP, step, str(src), str(work), json.dumps(cfg)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def fit(x: list[float], y: list[float]) -> tuple[float, float]:
    """Least-squares y = a + b x."""
    b, a = np.polyfit(np.asarray(x, float), np.asarray(y, float), 1)
    return float(a), float(b)


def _bench(path: Path) -> tuple[float, float]:
    with open(path) as fh:
        head, values = fh.readline().split("\t"), fh.readline().split("\t")
    row = dict(zip([h.strip() for h in head], [v.strip() for v in values]))
    rss = row.get("max_rss", "-")
    return float(row["s"]), float(rss) if rss not in ("-", "NA", "") else float("nan")


def work_jobs(work: Path, cfg: dict) -> dict[str, list[tuple[list, float, float]]]:
    """Rule -> [(cost terms [(model, units)], seconds, peak MB)] of every job of a built work folder."""
    from dexdata.resources import file_megabytes, parquet_rows, prepared_faces

    bench = work / "benchmarks"
    jobs: dict[str, list[tuple[float, float, float]]] = {}

    def add(rule: str, units: float, tsv: Path, extra: tuple = ()) -> None:
        jobs.setdefault(rule, []).append(([(rule, float(units)), *extra], *_bench(tsv)))

    for tsv in sorted((bench / "assets" / "prepare_object").glob("*.tsv")):
        status = json.loads((work / "assets" / "objects" / tsv.stem / "prepared" / "prepare.json").read_text())
        add("prepare_object", file_megabytes(status["spec"].get("files") or []), tsv)
    for tsv in sorted((bench / "assets" / "decompose_object").glob("*.tsv")):
        add("decompose_object", prepared_faces(work / "assets" / "objects" / tsv.stem / "prepared"), tsv)
    for tsv in sorted((bench / "assets" / "check_object_poses").glob("*.tsv")):
        add("check_object_poses", parquet_rows(work / "assets" / "objects" / tsv.stem / "stable"
                                               / "stable_poses.parquet"), tsv)
    steps = int(cfg["grasp"]["steps"])
    for tsv in sorted((bench / "seed" / "seed_grasps").glob("*/*.tsv")):
        summary = json.loads((work / "seed" / tsv.parent.name / f"{tsv.stem}.json").read_text())
        add("seed_grasps", int(summary["started"]) * steps, tsv, (("grasp_tests", int(summary["started"])),))
    for tsv in sorted((bench / "trajectories" / "plan_trajectories").glob("*/*.tsv")):
        add("plan_trajectories", parquet_rows(work / "seed" / tsv.parent.name / f"{tsv.stem}.parquet"), tsv)
    for tsv in sorted((bench / "simulate" / "simulate_lift").glob("*/*.tsv")):
        add("simulate_lift", parquet_rows(work / "trajectories" / tsv.parent.name / f"{tsv.stem}.parquet"), tsv)
    for tsv in sorted((bench / "generate" / "simulate_generated").glob("*/*/*.tsv")):
        hand, rnd = tsv.parent.parent.name, tsv.parent.name
        r = rnd.split("-")[1]
        traj = work / "generate" / hand / rnd / f"r{r}-trajectories" / f"{tsv.stem}.parquet"
        if traj.is_file():
            add("simulate_lift", parquet_rows(traj), tsv)
    for tsv in sorted((bench / "generate" / "train_dexsimple").glob("*/*.tsv")):
        add("train_dexsimple", int(cfg["generate"]["train"]["steps"]), tsv)
    return jobs


def fit_work(work: Path, cfg: dict) -> None:
    from dexdata.resources import cost_of

    jobs = work_jobs(work, cfg)
    print(f"machine: {machine()} (this machine; the work folder's jobs ran where it was built)")
    print(f"{'rule':<20} {'unit':<16} {'jobs':>5} {'units max':>10} {'s max':>7} {'MB max':>7} "
          f"{'fit s = a + b u':>22} {'model/measured':>15}")
    for rule, rows in sorted(jobs.items()):
        u = np.asarray([terms[0][1] for terms, _, _ in rows], float)
        s = np.asarray([sec for _, sec, _ in rows], float)
        mb = np.asarray([m for _, _, m in rows], float)
        a, b = fit(list(u), list(s)) if np.ptp(u) > 0 and len(rows) > 2 else (float(s.max()), 0.0)
        model_s = np.asarray([sum(cost_of(n).seconds(x) for n, x in terms) for terms, _, _ in rows])
        model_mb = np.asarray([max(cost_of(n).megabytes(x) for n, x in terms) for terms, _, _ in rows])
        print(f"{rule:<20} {cost_of(rule).unit:<16} {len(rows):>5} {u.max():>10.4g} {s.max():>7.1f} "
              f"{np.nanmax(mb):>7.0f} {a:>9.2f} + {b:>10.3g} u   s {np.min(model_s / s):.2f}x MB "
              f"{np.nanmin(model_mb / mb):.2f}x")
    print("model/measured: the smallest ratio over the rule's jobs (>= 1: the model, before the safety "
          "factor, covers every job)")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--subdivisions", type=int, nargs="*", default=[3, 4, 5, 6])
    p.add_argument("--config", type=Path, nargs="*", default=[])
    p.add_argument("--work", type=Path, default=None, help="fit from this built work folder instead")
    args = p.parse_args()
    full = load_config(*args.config)
    if args.work is not None:
        fit_work(args.work, full)
        return
    cfg = full["objects"]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for sub in args.subdivisions:
            src = Path(tmp) / f"scan{sub}.stl"
            mesh = scan_like(sub)
            mesh.export(src)
            work = Path(tmp) / f"work{sub}"
            prep = run_step("prepare", src, work, cfg)
            dec = run_step("decompose", src, work, cfg)
            rows.append({"faces_in": len(mesh.faces), "input_mb": src.stat().st_size / 1e6,
                         "faces_prepared": prep["num_faces"], "prepare_s": prep["seconds"],
                         "prepare_peak_mb": prep["peak_mb"], "coacd_s": dec["seconds"],
                         "coacd_peak_mb": dec["peak_mb"], "parts": dec["num_parts"]})
    print(f"machine: {machine()}")
    print(f"coacd: {json.dumps(cfg['coacd'])}; repair.max_faces {cfg['repair']['max_faces']}")
    print(f"{'faces in':>9} {'input MB':>9} {'faces prep':>10} {'prepare s':>10} {'prep MB':>8} "
          f"{'coacd s':>8} {'coacd MB':>9} {'parts':>6}")
    for r in rows:
        print(f"{r['faces_in']:>9} {r['input_mb']:>9.2f} {r['faces_prepared']:>10} {r['prepare_s']:>10.1f} "
              f"{r['prepare_peak_mb']:>8.0f} {r['coacd_s']:>8.1f} {r['coacd_peak_mb']:>9.0f} {r['parts']:>6}")
    a, b = fit([r["input_mb"] for r in rows], [r["prepare_s"] for r in rows])
    am, bm = fit([r["input_mb"] for r in rows], [r["prepare_peak_mb"] for r in rows])
    print(f"prepare: seconds = {a:.2f} + {b:.2f} x input MB; peak MB = {am:.0f} + {bm:.1f} x input MB")
    a, b = fit([r["faces_prepared"] for r in rows], [r["coacd_s"] for r in rows])
    am, bm = fit([r["faces_prepared"] for r in rows], [r["coacd_peak_mb"] for r in rows])
    print(f"coacd: seconds = {a:.2f} + {b * 1e3:.3f} x 1000 prepared faces; "
          f"peak MB = {am:.0f} + {bm * 1e3:.2f} x 1000 prepared faces")


if __name__ == "__main__":
    main()
