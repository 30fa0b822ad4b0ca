#!/usr/bin/env bash
# The DAG under a time limit with its GPU and host memory sampled, and the per-stage report
# (issue #15 item 3; docs/benchmarks.md "Per-stage run report"):
#
#   T_DAG=540 OUT=/tmp/out benchmarks/gpu_dag_run.sh --cores 16 --configfile config/gpu.yaml
#
# - starts benchmarks/dag_sampler.py (nvidia-smi where it is on PATH, and host memory) into
#   <work>/benchmarks/run-samples/ (kept in the work folder: a resumed run adds to the samples);
# - runs `python -m snakemake --rerun-incomplete <args>`, stopped by SIGINT after T_DAG seconds
#   where T_DAG is set (Snakemake cancels its running jobs and removes their outputs; the same
#   command again resumes: finished jobs are kept, --rerun-incomplete redoes a half-written one),
#   killed T_KILL seconds (default 60) later if it has not stopped;
# - stops the sampler and writes, into $OUT (default <work>/benchmarks/run-report): report.md,
#   report.json (benchmarks/dag_run_report.py), snakemake.log (this run's output) and a copy of
#   the samples.
#
# Exit status: Snakemake's; 75 when T_DAG stopped it (resumable: run the same command again).
# Environment: T_DAG, T_KILL, OUT, DAG_NVIDIA_SMI (the nvidia-smi to sample with, default
# nvidia-smi; a name not on PATH samples no GPU), DAG_SAMPLE_MS (default 500), PYTHON.
set -u -o pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
py="${PYTHON:-python}"
work="$("$py" "$repo/benchmarks/dag_run_report.py" workdir -- "$@")" || { echo "gpu_dag_run: cannot resolve the work folder of: $*" >&2; exit 2; }
samples="$work/benchmarks/run-samples"
out="${OUT:-$work/benchmarks/run-report}"
mkdir -p "$out" "$samples"

"$py" "$repo/benchmarks/dag_sampler.py" --out "$samples" --interval-ms "${DAG_SAMPLE_MS:-500}" \
    --nvidia-smi "${DAG_NVIDIA_SMI:-nvidia-smi}" &
sampler=$!
trap 'kill -TERM "$sampler" 2>/dev/null' EXIT  # the sampler never outlives the wrapper

limit=()
if [ -n "${T_DAG:-}" ]; then
    limit=(timeout --signal=INT --kill-after="${T_KILL:-60}" "$T_DAG")
fi
start=$(date +%s)
${limit[@]+"${limit[@]}"} "$py" -m snakemake --rerun-incomplete "$@" 2>&1 | tee "$out/snakemake.log"
status=${PIPESTATUS[0]}
end=$(date +%s)

kill -TERM "$sampler" 2>/dev/null
wait "$sampler" 2>/dev/null

if [ "$status" -eq 124 ] || [ "$status" -eq 137 ]; then
    echo "gpu_dag_run: stopped at T_DAG=${T_DAG}s after $((end - start)) s (status $status); run the same command again to resume" \
        | tee -a "$out/snakemake.log" >&2
    status=75
fi
"$py" "$repo/benchmarks/dag_run_report.py" --work "$work" --samples "$samples" --out "$out/report.md" \
    --json "$out/report.json" || echo "gpu_dag_run: the report failed" >&2
cp "$samples"/* "$out/" 2>/dev/null
echo "gpu_dag_run: snakemake status $status, $((end - start)) s; report and samples in $out" >&2
exit "$status"
