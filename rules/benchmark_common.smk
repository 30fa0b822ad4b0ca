# Input and parameter functions of rules/benchmark.smk (included from there; kept out of
# rules/common.smk). `snakemake --lint` wants rules and functions in separate files.


def bench_release():
    """The benchmark's release folder: benchmark.release, or the release this config builds."""
    named = config["benchmark"]["release"]
    if named is None:
        rel = config["release"]
        return os.path.join(release_root(), rel["name"], rel["version"])
    return named if os.path.isabs(named) else os.path.join(workflow.basedir, named)


def bench_release_input():
    """What the benchmark's jobs wait for: the release receipt when the release is this config's
    (so it is built first), else the named release's manifest (which must exist)."""
    if config["benchmark"]["release"] is None:
        return release_receipt()
    manifest = os.path.join(bench_release(), "meta", "manifest.json")
    if not os.path.isfile(manifest):
        raise ValueError(
            f"benchmark.release: {bench_release()} is not a dexdata release (no meta/manifest.json)"
        )
    return local(manifest)


def bench_eval_gpus():
    """The `gpu` resource of the evaluate jobs: 1 where they run on MuJoCo Warp (benchmark.backend
    mjwarp) and the device is CUDA, else unset (SAPIEN and MuJoCo C run on the CPU)."""
    mjwarp = config["benchmark"]["backend"] == "mjwarp"
    return 1 if mjwarp and config["device"].startswith("cuda") else None


def bench_hands():
    hands = config["benchmark"]["hands"]
    return list(HANDS if hands is None else hands)


def bench_block(key):
    """A structured block of the benchmark config (network, train) as one param."""
    return ConfigValue(config["benchmark"][key])


def bench_train():
    """benchmark.train as the training job's param, without `threads` (the rule's `threads:`; it
    changes no checkpoint, so a new thread count reruns no training)."""
    train = {k: v for k, v in config["benchmark"]["train"].items() if k != "threads"}
    return ConfigValue(train)


def bench_fraction(value):
    """A training fraction as its wildcard value (1 -> "1.0", 0.1 -> "0.1")."""
    return repr(float(value))


def bench_runs():
    """(policy, fraction) of every training run: each policy on every demonstration, the scaling
    policies on every scaling fraction too."""
    bench = config["benchmark"]
    runs = {(p, bench_fraction(1.0)) for p in bench["policies"]}
    runs |= {
        (p, bench_fraction(f))
        for p in bench["scaling"]["policies"]
        for f in bench["scaling"]["fractions"]
    }
    return sorted(runs)


def get_benchmark_episodes(wildcards):
    return [
        work(paths.BENCH_EPISODES, task=t, hand=h, policy=p, fraction=f)
        for t in config["benchmark"]["tasks"]
        for h in bench_hands()
        for p, f in bench_runs()
    ]


def get_benchmark_targets(wildcards):
    return [
        work(paths.BENCH_RESULTS),
        work(paths.BENCH_RESULTS_MD),
        work(paths.BENCH_SCALING_PNG),
    ]
