# The release: the accepted demonstrations of every task and hand, published as a versioned
# folder (docs/release.md). The output is a receipt in the work folder; the release folder itself
# is written whole and never overwritten with other content.


rule release:
    input:
        unpack(get_release_input),
    output:
        work(paths.RELEASE_RECEIPT.format(**config["release"])),
    log:
        log_path("release", "release", "{name}-{version}".format(**config["release"])),
    benchmark:
        benchmark_path(
            "release", "release", "{name}-{version}".format(**config["release"])
        )
    conda:
        "../environments/conda.yaml"
    params:
        args=get_release_args,
    shell:
        "python -m dexdata.release build {params.args} --lift-datasets {input.lift}"
        " --articulation {input.articulation} --objects-index {input.index}"
        " --generate-summary {input.summary} --out {output} > {log} 2>&1"
