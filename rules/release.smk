# The release: the accepted demonstrations of every task and hand, published as a versioned
# folder (docs/release.md). The outputs are a receipt and a copy of the release's report.html in
# the work folder; the release folder itself is written whole and never overwritten with other content.


rule release:
    input:
        unpack(get_release_input),
    output:
        receipt=work(paths.RELEASE_RECEIPT.format(**config["release"])),
        report=report(
            work(paths.RELEASE_REPORT.format(**config["release"])),
            caption="../report/release.rst",
            category="Release",
        ),
    log:
        log_path("release", "release", "{name}-{version}".format(**config["release"])),
    benchmark:
        benchmark_path(
            "release", "release", "{name}-{version}".format(**config["release"])
        )
    conda:
        "../environments/conda.yaml"
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        args=get_release_args,
    shell:
        "python -m dexdata.release build {params.args} --lift-datasets {input.lift}"
        " --articulation {input.articulation} --objects-index {input.index}"
        " --generate-summary {input.summary} --out {output.receipt}"
        " --out-report {output.report} > {log} 2>&1"
