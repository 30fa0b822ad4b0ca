import json

from dexdata.seed.summary import combine_summaries


def test_shard_summaries_combine_into_weighted_means(tmp_path):
    shards = [
        {"hand": "h", "items": 2, "started": 10, "kept": 4, "non_finite": 1, "seconds_optimise": 1.5,
         "metrics": {"hands": {"h": {"num_grasps": 4, "sr_all6": 0.5, "sr_any": 1.0, "q1_mean": 0.1, "pen_mean_mm": 1.0}}}},
        {"hand": "h", "items": 1, "started": 5, "kept": 1, "non_finite": 0, "seconds_optimise": 0.5,
         "metrics": {"hands": {"h": {"num_grasps": 1, "sr_all6": 0.0, "sr_any": 0.0, "q1_mean": 0.6, "pen_mean_mm": 2.0}}}},
        {"hand": "h", "items": 0, "started": 0, "kept": 0, "non_finite": 0, "seconds_optimise": 0.0, "metrics": {}},
    ]
    paths = []
    for i, s in enumerate(shards):
        p = tmp_path / f"s{i}.json"
        p.write_text(json.dumps(s))
        paths.append(p)
    out = combine_summaries(paths, tmp_path / "all.json")["h"]
    assert (out["shards"], out["started"], out["kept"], out["non_finite"]) == (3, 15, 5, 1)
    assert out["kept_fraction"] == 5 / 15
    assert out["sr_all6"] == 2 / 5 and out["sr_any"] == 4 / 5
    assert abs(out["q1_mean"] - 0.2) < 1e-12 and abs(out["pen_mean_mm"] - 1.2) < 1e-12
    assert json.loads((tmp_path / "all.json").read_text())["h"]["kept"] == 5
