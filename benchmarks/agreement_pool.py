"""The study set of the label-agreement study (issue #14 item 3): lift trajectories near SAPIEN's
decision boundary, stratified by hand and object family, in a self-contained folder.

    # after a default run (`snakemake --cores 2 simulate`), one process (SAPIEN ~12 lift rollouts/s per core)
    python benchmarks/agreement_pool.py --workdir data/work --out data/agreement-study --candidates 110
    python benchmarks/agreement_pool.py --workdir data/work --out data/agreement-study --candidates 140 --extend

Sources: every lift trajectory of the work folder (``trajectories/<hand>/shard-*.parquet`` and the
generate rounds' ``generate/<hand>/round-*/r*-trajectories/shard-*.parquet``, duplicates dropped),
each kept as it is (variant 0) and perturbed by :func:`perturb` until its (hand, family) stratum
has about ``--candidates`` candidates (:func:`variants_per_source`), a seeded
generator (the seed is a hash of ``--seed`` and the trajectory's key and variant, so a candidate
does not depend on the others or on their order):

* the object's start pose shifted on the table by a distance uniform in [0, ``max_shift_m``] in a
  uniform direction and turned about the world z axis through its origin by a yaw uniform in
  +-``max_yaw_rad`` (the hand's targets stay: the grasp lands off its planned place);
* the squeeze scaled: for every frame from the key frame on, the actuated joints' targets become
  ``q_key + s (q_t - q_key)`` with ``s`` uniform in [``squeeze_lo``, ``squeeze_hi``] (s = 0: no
  squeeze beyond the key pose, a weaker grip; s > 1: a harder one).

Every candidate is labelled by SAPIEN (the stage's lift task and parameters, through the backend
interface, :func:`label_items`). A second pass (``--extend``, on the folder the first wrote) adds ``--candidates`` more
of a milder perturbation (:data:`NEAR`: small pose changes, a harder squeeze) to every stratum
whose first pass had some but fewer than ``--per-stratum / 2`` successes. Per (hand, family)
stratum, :func:`select_balanced` keeps up to ``--per-stratum / 2`` successes and as many
failures, a one-sided stratum filled up with the other class to ``--fill-to`` items, so that
SAPIEN's success rate is near 50%. The study folder (:func:`write_study`): ``items.parquet`` (one row per
selected item: keys, family, perturbation, the perturbed frames, object and base pose, key frame,
SAPIEN's label, rise and final centre-of-mass displacement), ``study.json`` (the lift, rollout
and simulator parameters, the generator's settings, counts, machine), ``hands/<hand>/model`` (the
floating hand's model folder, its mesh files copied beside it and the URDF pointing at them) and
``objects/<object_id>/coacd`` (the convex parts). :func:`read_study` turns it back into batch items
on a machine with dexdata's sources and an engine, but no SAPIEN and no work folder.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import shutil
import sys
import time
from collections import Counter, defaultdict
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from dexdata.physics import LiftParams, RolloutParams, SimObject, SimParams, Trajectory

STUDY_VERSION = "1"
HANDS = ("shadow", "inspire", "ability")


@dataclass(frozen=True)
class PerturbParams:
    """The ranges of :func:`perturb` (module docstring)."""

    max_shift_m: float = 0.012
    max_yaw_rad: float = float(np.deg2rad(12.0))
    squeeze_lo: float = 0.0
    squeeze_hi: float = 1.3


# the second pass (``--extend``) for strata with too few SAPIEN successes: small pose changes and
# a harder squeeze (docs/benchmarks.md: the squeeze decides most lifts)
NEAR = PerturbParams(max_shift_m=0.004, max_yaw_rad=float(np.deg2rad(4.0)), squeeze_lo=1.0, squeeze_hi=2.0)


def family_of(object_id: str, source: str | None = None) -> str:
    """The object's family: ``procedural:<family>:<seed>`` sources and ``proc-<family>-NNNN`` ids
    give ``<family>``; any other object its id without a trailing number."""
    if source and source.startswith("procedural:"):
        return source.split(":")[1]
    m = re.fullmatch(r"proc-(.+)-\d+", object_id)
    if m:
        return m.group(1)
    return re.sub(r"[-_]?\d+$", "", object_id) or object_id


def candidate_seed(seed: int, hand: str, object_id: str, scale_m: float, pose_id: int, grasp_id: int,
                   source: str, variant: int) -> int:
    """The generator seed of one candidate: a hash of the run's seed and the candidate's key."""
    text = f"{seed}/{hand}/{object_id}/{scale_m:.6g}/{pose_id}/{grasp_id}/{source}/{variant}"
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


def perturb(frames: np.ndarray, key_frame: int, obj_pos, obj_quat_wxyz, rng_seed: int, variant: int,
            params: PerturbParams = PerturbParams()) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """(frames, object position, object quaternion wxyz, perturbation) of one candidate; variant 0
    is the trajectory unchanged. Deterministic in its arguments (``rng_seed``: :func:`candidate_seed`)."""
    frames = np.array(frames, np.float32, copy=True)
    pos = np.array(obj_pos, np.float64).reshape(3)
    quat = np.array(obj_quat_wxyz, np.float64).reshape(4)
    if variant == 0:
        return frames, pos, quat, {"shift_x_m": 0.0, "shift_y_m": 0.0, "yaw_rad": 0.0, "squeeze_scale": 1.0}
    rng = np.random.default_rng(rng_seed)
    dist = rng.uniform(0.0, params.max_shift_m)
    ang = rng.uniform(0.0, 2 * np.pi)
    yaw = rng.uniform(-params.max_yaw_rad, params.max_yaw_rad)
    squeeze = rng.uniform(params.squeeze_lo, params.squeeze_hi)
    dx, dy = dist * np.cos(ang), dist * np.sin(ang)
    pos = pos + np.array([dx, dy, 0.0])
    r = Rotation.from_euler("z", yaw) * Rotation.from_quat([quat[1], quat[2], quat[3], quat[0]])
    x, y, z, w = r.as_quat()
    quat = np.array([w, x, y, z])
    k = int(key_frame)
    q_key = frames[k, 6:].astype(np.float64)
    frames[k:, 6:] = (q_key + squeeze * (frames[k:, 6:].astype(np.float64) - q_key)).astype(np.float32)
    return frames, pos, quat, {"shift_x_m": float(dx), "shift_y_m": float(dy), "yaw_rad": float(yaw),
                               "squeeze_scale": float(squeeze)}


def select_balanced(labels: list[bool], strata: list, per_stratum: int, seed: int,
                    fill_to: int | None = None) -> list[int]:
    """Indices (sorted) of a balanced selection: per stratum up to ``per_stratum // 2`` successes
    and as many failures; a stratum short of one class is filled up with the other to ``fill_to``
    items (default ``per_stratum``: as full as it can be; less keeps a one-sided stratum small, so
    the set stays near 50% success). Seeded shuffle within each stratum and class."""
    rng = np.random.default_rng(seed)
    groups: dict = defaultdict(lambda: ([], []))
    for i, (ok, s) in enumerate(zip(labels, strata)):
        groups[s][0 if ok else 1].append(i)
    out = []
    for s in sorted(groups, key=str):
        yes, no = (list(rng.permutation(g)) for g in groups[s])
        b = min(len(yes), len(no), per_stratum // 2)  # of each class
        total = min(per_stratum, max(per_stratum if fill_to is None else fill_to, 2 * b))
        n_yes = b + min(len(yes) - b, total - 2 * b)
        n_no = b + min(len(no) - b, total - n_yes - b)
        out += yes[:n_yes] + no[:n_no]
    return sorted(int(i) for i in out)


def split_halves(strata: list, seed: int) -> list[str]:
    """'cal' or 'held' per item: a seeded shuffle of each stratum, its first half (rounded down)
    calibration, the rest held out."""
    rng = np.random.default_rng(seed)
    groups: dict = defaultdict(list)
    for i, s in enumerate(strata):
        groups[s].append(i)
    out = [""] * len(strata)
    for s in sorted(groups, key=str):
        idx = list(rng.permutation(groups[s]))
        for j, i in enumerate(idx):
            out[int(i)] = "cal" if j < len(idx) // 2 else "held"
    return out


# -- labelling through the backend interface ---------------------------------------------------------
def label_items(backend, model_dir: Path, trajs: list[Trajectory], objs: list[SimObject], lift: LiftParams,
                rollout: RolloutParams, sim: SimParams) -> tuple[list[dict], float]:
    """One backend batch (``backend``: a registry name or a backend instance; its ``lift_rollouts``
    on the stage's items, then the stage's verdict):
    per item success, failure reason, rise of the centre of mass [m] and its final displacement
    (world, m); and the wall seconds of the batch."""
    from dexdata.physics.batch import floating_hand, lift_item
    from dexdata.physics.registry import get_backend
    from dexdata.physics.tasks import lift_result

    hand = floating_hand(model_dir)
    items = [lift_item(t, o, hand.num_actuated, hand.name, lift, rollout, f"item {i}")
             for i, (t, o) in enumerate(zip(trajs, objs))]
    t0 = time.perf_counter()
    engine = get_backend(backend) if isinstance(backend, str) else backend
    obs = engine.lift_rollouts(model_dir, items, rollout, sim) if items else []
    secs = time.perf_counter() - t0
    out = []
    for o, t in zip(obs, trajs):
        r = lift_result(o, t, lift, hand.finger_of)
        d = np.asarray(o.final_com_world_m, np.float64) - np.asarray(o.start_com_world_m, np.float64)
        out.append({"success": bool(r.success), "reason": r.failure_reason, "rise_m": float(d[2]),
                    "com_shift_m": d.tolist(), "com_displacement_m": float(np.linalg.norm(d)),
                    "frames_run": int(o.frames_run)})
    return out, secs


# -- the work folder -----------------------------------------------------------------------------
def source_shards(work: Path, hand: str) -> list[Path]:
    return (sorted((work / "trajectories" / hand).glob("shard-*.parquet"))
            + sorted((work / "generate" / hand).glob("round-*/r*-trajectories/shard-*.parquet")))


def load_sources(work: Path, hands: list[str], cfg: dict) -> tuple[dict, dict]:
    """Per hand: the distinct lift trajectory rows of every source shard (``_source``: the shard's
    path in the work folder, ``_row``: its row); and per hand its RolloutParams."""
    from dexdata.sim import stage

    objects_dirs = sorted((work / "assets" / "objects").iterdir())
    rows_of, rollout_of = {}, {}
    for hand in hands:
        seen, rows = set(), []
        for shard in source_shards(work, hand):
            _, rs, _, r = stage._task_rows(shard, hand, objects_dirs, "lift", cfg["simulate"])
            if not rs:
                continue
            if hand in rollout_of and rollout_of[hand] != r:
                sys.exit(f"{shard}: other rollout parameters than the hand's earlier shards")
            rollout_of[hand] = r
            for i, x in enumerate(rs):
                key = hashlib.sha1(np.asarray(x["frames"], np.float32).tobytes()
                                   + repr((x["object_id"], x["scale_m"], x["pose_id"],
                                           x["object_pos_world_m"])).encode()).hexdigest()
                if key in seen:
                    continue
                seen.add(key)
                rows.append({**x, "_source": str(shard.relative_to(work)), "_row": i})
        if rows:
            rows_of[hand] = rows
    return rows_of, rollout_of


def _pose(quat_wxyz) -> np.ndarray:
    t = np.eye(4)
    w, x, y, z = quat_wxyz
    t[:3, :3] = Rotation.from_quat([x, y, z, w]).as_matrix()
    return t


def variants_per_source(rows_of: dict, families: dict, per_stratum: int) -> dict:
    """(hand, family) -> candidates per source trajectory (variant 0 included): ``per_stratum``
    candidates per stratum, rounded up, so that a stratum of few trajectories gets as many candidates."""
    n = Counter((h, families[x["object_id"]]) for h, rows in rows_of.items() for x in rows)
    return {k: -(-per_stratum // c) for k, c in n.items()}


def candidates(rows_of: dict, families: dict, per_stratum: int, seed: int, pp: PerturbParams,
               mode: str = "wide", strata: set | None = None) -> list[dict]:
    """Every source row's variants (:func:`variants_per_source`; a row per candidate, the perturbed
    fields set): mode "wide" variants 0..V-1 (0: the trajectory as it is), any other mode 1..V
    (its name in the seed), only of the (hand, family) ``strata`` given (None: all)."""
    out = []
    nv = variants_per_source(rows_of, families, per_stratum)
    first = 0 if mode == "wide" else 1
    for hand, rows in rows_of.items():
        for x in rows:
            if strata is not None and (hand, families[x["object_id"]]) not in strata:
                continue
            for v in range(first, first + nv[(hand, families[x["object_id"]])]):
                s = candidate_seed(seed, hand, x["object_id"], x["scale_m"], x["pose_id"], x["grasp_id"],
                                   f"{x['_source']}#{x['_row']}" + ("" if mode == "wide" else f"#{mode}"), v)
                frames, pos, quat, pert = perturb(x["frames"], x["key_frame"], x["object_pos_world_m"],
                                                  x["object_quat_wxyz_world"], s, v, pp)
                out.append({"hand": hand, "object_id": x["object_id"], "family": families[x["object_id"]],
                            "scale_m": float(x["scale_m"]), "pose_id": int(x["pose_id"]),
                            "grasp_id": int(x["grasp_id"]), "source": x["_source"], "source_row": int(x["_row"]),
                            "mode": mode, "variant": v, **pert, "frames": frames, "key_frame": int(x["key_frame"]),
                            "object_pos_world_m": pos.tolist(), "object_quat_wxyz_world": quat.tolist(),
                            "base_quat_wxyz_world": [float(q) for q in x["base_quat_wxyz_world"]],
                            "control_hz": float(x["control_hz"])})
    return out


def sim_inputs(rows: list[dict], objects_root: Path) -> tuple[list[Trajectory], list[SimObject]]:
    """The Trajectory and SimObject of each candidate row (objects from ``<objects_root>/<id>/coacd``)."""
    trajs = [Trajectory.coerce({"frames": np.asarray(r["frames"], np.float32), "key_frame": r["key_frame"],
                                "base_pose_world": _pose(r["base_quat_wxyz_world"])}) for r in rows]
    objs = [SimObject.from_coacd_dir(objects_root / r["object_id"] / "coacd", r["scale_m"], r["object_pos_world_m"],
                                     r["object_quat_wxyz_world"]) for r in rows]
    return trajs, objs


# -- the study folder ----------------------------------------------------------------------------
def copy_hand_model(src_model: Path, dst_model: Path) -> None:
    """``src_model`` (model.json, sim_floating.urdf, sim.urdf) to ``dst_model``, every mesh file the
    URDFs name copied into ``dst_model/meshes`` and the URDFs pointing there (relative paths)."""
    dst_model.mkdir(parents=True, exist_ok=True)
    (dst_model / "meshes").mkdir(exist_ok=True)
    for f in src_model.iterdir():
        if f.suffix != ".urdf":
            shutil.copy2(f, dst_model / f.name)
            continue
        text = f.read_text()
        names: dict[str, str] = {}

        def repl(m):
            orig = m.group(1)
            p = Path(orig.removeprefix("file://"))
            p = p if p.is_absolute() else f.parent / p
            if orig not in names:
                stem = f"{len(names):03d}_{p.name}"
                shutil.copy2(p, dst_model / "meshes" / stem)
                names[orig] = f"meshes/{stem}"
            return f'filename="{names[orig]}"'

        (dst_model / f.name).write_text(re.sub(r'filename="([^"]+)"', repl, text))


def items_table(rows: list[dict]):
    """The study's items.parquet: one row per item (frames as a list of float32 rows)."""
    import pyarrow as pa

    cols: dict = defaultdict(list)
    for r in rows:
        for k, v in r.items():
            cols[k].append(v.tolist() if isinstance(v, np.ndarray) else v)
    cols["frames"] = pa.array(cols["frames"], pa.list_(pa.list_(pa.float32())))
    return pa.table(dict(cols))


def write_items(out: Path, rows: list[dict]) -> None:
    """The items twice: ``items.parquet``, and for a machine without pyarrow ``items.json`` (every
    column but the frames) with ``frames.npz`` (per hand ``frames_<hand>`` (N, F, 6 + A) float32
    and ``index_<hand>``, the items' rows)."""
    import pyarrow.parquet as pq

    out.mkdir(parents=True, exist_ok=True)
    pq.write_table(items_table(rows), out / "items.parquet", compression="zstd", compression_level=9)
    (out / "items.json").write_text(json.dumps([{k: (v.tolist() if isinstance(v, np.ndarray) else v)
                                                 for k, v in r.items() if k != "frames"} for r in rows]))
    arrays = {}
    for hand in sorted({r["hand"] for r in rows}):
        idx = [i for i, r in enumerate(rows) if r["hand"] == hand]
        arrays[f"frames_{hand}"] = np.stack([np.asarray(rows[i]["frames"], np.float32) for i in idx])
        arrays[f"index_{hand}"] = np.asarray(idx, np.int64)
    np.savez_compressed(out / "frames.npz", **arrays)


def write_study(out: Path, rows: list[dict], work: Path, meta: dict) -> None:
    """The study folder (module docstring; the items: :func:`write_items`)."""
    write_items(out, rows)
    for hand in sorted({r["hand"] for r in rows}):
        copy_hand_model(work / "assets" / "hands" / hand / "model", out / "hands" / hand / "model")
    for oid in sorted({r["object_id"] for r in rows}):
        dst = out / "objects" / oid / "coacd"
        dst.mkdir(parents=True, exist_ok=True)
        for f in (work / "assets" / "objects" / oid / "coacd").iterdir():
            if f.suffix in (".obj", ".json"):
                shutil.copy2(f, dst / f.name)
    (out / "study.json").write_text(json.dumps(meta, indent=1))


def read_study(folder: Path) -> tuple[dict, list[dict]]:
    """(study.json, the item rows) of a study folder."""
    meta = json.loads((folder / "study.json").read_text())
    try:
        import pyarrow.parquet as pq
    except ImportError:  # a GPU box without pyarrow: items.json and frames.npz
        rows = json.loads((folder / "items.json").read_text())
        with np.load(folder / "frames.npz") as z:
            for hand in {r["hand"] for r in rows}:
                for i, f in zip(z[f"index_{hand}"], z[f"frames_{hand}"]):
                    rows[int(i)]["frames"] = f
        return meta, rows
    return meta, pq.read_table(folder / "items.parquet").to_pylist()


def study_params(meta: dict, hand: str) -> tuple[LiftParams, RolloutParams, SimParams]:
    return (LiftParams(**meta["lift"]), RolloutParams(**meta["rollout"][hand]), SimParams(**meta["sim"]))


def folder_bytes(folder: Path) -> int:
    return sum(f.stat().st_size for f in folder.rglob("*") if f.is_file())


def sapien_pass(cands: list[dict], rows_of: dict, work: Path, lift: LiftParams, rollout_of: dict,
                sim: SimParams) -> float:
    """Label ``cands`` with SAPIEN in place (``sapien_*`` fields), one batch per hand; the seconds."""
    secs_total = 0.0
    for hand in rows_of:
        sel = [c for c in cands if c["hand"] == hand]
        if not sel:
            continue
        trajs, objs = sim_inputs(sel, work / "assets" / "objects")
        got, secs = label_items("sapien", work / "assets" / "hands" / hand / "model", trajs, objs, lift,
                                rollout_of[hand], sim)
        secs_total += secs
        for c, g in zip(sel, got):
            c.update({f"sapien_{k}": v for k, v in g.items()})
        print(f"{hand}: {len(sel)} SAPIEN rollouts in {secs:.0f} s ({len(sel) / secs:.1f}/s), "
              f"success {sum(g['success'] for g in got)}, {dict(Counter(g['reason'] for g in got))}", flush=True)
    return secs_total


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--workdir", type=Path, default=Path("data/work"))
    p.add_argument("--out", type=Path, default=Path("data/agreement-study"))
    p.add_argument("--hands", nargs="+", default=list(HANDS))
    p.add_argument("--config", nargs="*", default=[])
    p.add_argument("--candidates", type=int, default=110,
                   help="candidates per (hand, family) stratum (its trajectories and their perturbed copies)")
    p.add_argument("--per-stratum", type=int, default=90, help="items kept per (hand, family) stratum, at most")
    p.add_argument("--fill-to", type=int, default=20,
                   help="a stratum short of successes (or failures) is filled with the other class up to this")
    p.add_argument("--seed", type=int, default=14)
    p.add_argument("--limit", type=int, default=0, help="first N candidates per hand only (a smoke test)")
    p.add_argument("--extend", action="store_true",
                   help="second pass on the study folder --out: for every stratum whose first pass had some "
                        "but fewer than per-stratum / 2 SAPIEN successes, --candidates more of the NEAR perturbation; "
                        "then select again from the folder's items and these")
    args = p.parse_args()
    from dexdata.config import load_config
    from dexdata.machine import describe
    import pyarrow.parquet as pq

    cfg = load_config(*args.config)
    work = args.workdir
    objects = pq.read_table(work / "assets" / "objects.parquet", columns=["object_id", "source"]).to_pylist()
    families = {o["object_id"]: family_of(o["object_id"], o["source"]) for o in objects}
    rows_of, rollout_of = load_sources(work, args.hands, cfg)
    if not rows_of:
        sys.exit(f"no lift trajectories under {work}")
    lift = LiftParams.from_config(cfg["simulate"].get("lift", {}))
    sim = SimParams.from_config(cfg["objects"]["sim"])
    if args.extend:
        meta, old = read_study(args.out)
        for r in old:
            r.setdefault("mode", "wide")
        if "passes" not in meta:  # a folder of one pass
            meta["passes"] = [{"mode": "wide", "perturb": meta["perturb"], "candidates": meta["candidates"],
                               "sapien_success": meta["candidate_sapien_success"],
                               "sapien_seconds": meta["candidates"] / meta["sapien_rollouts_per_s"],
                               "machine": meta["machine"], "strata": "all"}]
        short = {tuple(k.split("/")) for k, t in meta["strata"].items() if 0 < t[1] < args.per_stratum // 2}
        pp, mode = NEAR, "near"
    else:
        meta, old, short, pp, mode = {}, [], None, PerturbParams(), "wide"
    cands = candidates(rows_of, families, args.candidates, args.seed, pp, mode, short)
    if args.limit:
        per: Counter = Counter()
        cands = [c for c in cands if (per.update([c["hand"]]) or per[c["hand"]] <= args.limit)]
    print(f"machine: {describe('cpu')}\nload average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{sum(len(r) for r in rows_of.values())} source trajectories "
          f"({', '.join(f'{h} {len(r)}' for h, r in rows_of.items())}); {len(cands)} {mode} candidates"
          + (f" of {len(short)} strata short of successes" if args.extend else ""), flush=True)
    secs_total = sapien_pass(cands, rows_of, work, lift, rollout_of, sim)
    pool = old + cands
    chosen = [pool[i] for i in select_balanced([c["sapien_success"] for c in pool],
                                               [(c["hand"], c["family"]) for c in pool], args.per_stratum, args.seed,
                                               args.fill_to)]
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    # stratum -> first-pass candidates, their SAPIEN successes, second-pass candidates, successes, chosen, chosen ok
    table: dict = defaultdict(lambda: [0, 0, 0, 0, 0, 0])
    for k, t in meta.get("strata", {}).items():
        table[tuple(k.split("/"))][:2] = t[:2]
    for c in cands:
        t = table[(c["hand"], c["family"])]
        t[2 * (mode != "wide")] += 1
        t[2 * (mode != "wide") + 1] += c["sapien_success"]
    for c in chosen:
        t = table[(c["hand"], c["family"])]
        t[4] += 1
        t[5] += c["sapien_success"]
    print("\n| hand | family | candidates (wide) | SAPIEN ok | candidates (near) | SAPIEN ok | selected | "
          "selected SAPIEN ok |\n|---|---|---:|---:|---:|---:|---:|---:|")
    for (h, f), t in sorted(table.items()):
        print(f"| {h} | {f} | " + " | ".join(map(str, t)) + " |")
    tot = [sum(t[i] for t in table.values()) for i in range(6)]
    print("| all | | " + " | ".join(map(str, tot)) + " |")
    for hand in sorted({c["hand"] for c in chosen}):
        n = [c["sapien_success"] for c in chosen if c["hand"] == hand]
        print(f"{hand}: {len(n)} items, SAPIEN success {sum(n) / len(n):.1%}")
    passes = meta.get("passes", []) + [{"mode": mode, "perturb": asdict(pp), "candidates": len(cands),
                                        "sapien_success": sum(c["sapien_success"] for c in cands),
                                        "sapien_seconds": secs_total, "machine": describe("cpu"),
                                        "strata": sorted("/".join(s) for s in short) if short else "all"}]
    rollouts = sum(x["candidates"] for x in passes)
    secs = sum(x["sapien_seconds"] for x in passes)
    meta = {"study_version": STUDY_VERSION, "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "source_workdir": str(work.resolve()), "seed": args.seed, "candidates_per_stratum": args.candidates,
            "per_stratum": args.per_stratum, "fill_to": args.fill_to, "passes": passes, "lift": asdict(lift), "sim": asdict(sim),
            "rollout": {h: asdict(r) for h, r in rollout_of.items()}, "machine": describe("cpu"),
            "candidates": rollouts, "items": len(chosen), "sapien_success": sum(c["sapien_success"] for c in chosen),
            "sapien_rollouts_per_s": rollouts / secs if secs else None,
            "strata": {f"{h}/{f}": t for (h, f), t in sorted(table.items())}}
    if args.extend:
        for f in ("items.parquet", "items.json", "frames.npz"):
            (args.out / f).unlink(missing_ok=True)
    write_study(args.out, chosen, work, meta)
    print(f"\nwrote {args.out} ({len(chosen)} items, {folder_bytes(args.out) / 2**20:.1f} MiB); SAPIEN "
          f"{meta['sapien_rollouts_per_s']:.1f} rollouts/s over {rollouts} candidates")


if __name__ == "__main__":
    main()
