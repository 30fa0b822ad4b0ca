"""The evaluation stage: single-frame grasp synthesis on held-out objects (docs/results.md).

:func:`dexdata.evaluate.stage.evaluate_synthesis` trains DexSimple on the train split's seed
grasps of one hand, samples grasps for the test split's objects and measures them with the seed
engine's metrics (:mod:`dexdata.metrics.grasps`), without and with post-optimisation, for the
full model and the loss ablations. :func:`dexdata.evaluate.stage.write_report` gathers every
hand's table into one CSV and a Markdown table.
"""


# keys whose null means "not set": in the slice only when set, so a config that spells out the null
# plans the same job as one without the key (and as before the key existed)
NULL_IS_ABSENT = ("train_sizes", "epochs")


def config_slice(cfg: dict) -> dict:
    """What the evaluation reads of the whole (validated) config; the rule and ``dexdata evaluate``
    pass the same slice, so editing any other key does not rerun it. ``train_sizes`` (the learning
    curve) and ``epochs`` are in it only when set (:data:`NULL_IS_ABSENT`)."""
    g, grasp = cfg["generate"], cfg["grasp"]
    ev = {k: v for k, v in cfg["evaluate"].items() if k != "hands" and not (k in NULL_IS_ABSENT and v is None)}
    return {"evaluate": ev,
            "generate": {"model": g["model"], "train": g["train"], "post_opt": g["post_opt"]},
            "grasp": {k: grasp[k] for k in ("scene", "scales", "poses_per_scale", "max_dist_m", "metrics")
                      if k in grasp},
            "objects": {"sim": cfg["objects"]["sim"]}}
