"""The evaluation stage: single-frame grasp synthesis on held-out objects (docs/results.md).

:func:`dexdata.evaluate.stage.evaluate_synthesis` trains DexSimple on the train split's seed
grasps of one hand, samples grasps for the test split's objects and measures them with the seed
engine's metrics (:mod:`dexdata.metrics.grasps`), without and with post-optimisation, for the
full model and the loss ablations. :func:`dexdata.evaluate.stage.write_report` gathers every
hand's table into one CSV and a Markdown table.
"""


def config_slice(cfg: dict) -> dict:
    """What the evaluation reads of the whole (validated) config; the rule and ``dexdata evaluate``
    pass the same slice, so editing any other key does not rerun it. ``train_sizes`` is in it only
    when set (null or absent: no learning curve, the slice of before the curve existed)."""
    g, grasp = cfg["generate"], cfg["grasp"]
    ev = {k: v for k, v in cfg["evaluate"].items() if k != "hands" and not (k == "train_sizes" and v is None)}
    return {"evaluate": ev,
            "generate": {"model": g["model"], "train": g["train"], "post_opt": g["post_opt"]},
            "grasp": {k: grasp[k] for k in ("scene", "scales", "poses_per_scale", "max_dist_m", "metrics")
                      if k in grasp},
            "objects": {"sim": cfg["objects"]["sim"]}}
