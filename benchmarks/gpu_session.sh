#!/usr/bin/env bash
# The last call of a GPU session for issue #14 (after the calls that stage the offline parts,
# `python3 environments/offline.py plan`): install, then every measurement, each under its own time
# limit so that one slow step leaves the others' results; everything lands in $OUT.
#
#   carry: .device/offline/manifest.json, the last part, data/agreement-study
#   run:   bash benchmarks/gpu_session.sh
#
# 1. the label agreement study's MuJoCo Warp column (held-out half, the default MuJoCo setting,
#    against SAPIEN and the stored MuJoCo C labels): $OUT/agreement-mjwarp.{json,txt}
# 2. lift and grasp-test throughput per hand at 1k / 4k / 16k worlds: $OUT/throughput-<hand>.txt
# 3. closed-loop policy evaluation throughput (T_POLICY_EVAL=0 skips it, as any step's limit 0 does) (issue #18 item 3: episodes/s of the mujoco and mjwarp
#    evaluation backends, policy on the GPU, Inspire, 64 / 256 / 1024 episodes; --batch 16384: the
#    inspire throughput step's batched-field size, so its compiled kernels may be reused):
#    $OUT/policy-eval-throughput.{txt,json}
set -uo pipefail  # (warp's default kernel cache: the steps share its compiled kernels)
cd "$(dirname "$0")/.."
OUT=${OUT:-/tmp/gpu-out}
mkdir -p "$OUT"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv > "$OUT/gpu.csv" 2>&1
if ! bash benchmarks/gpu_install.sh > "$OUT/install.log" 2>&1; then
    tail -20 "$OUT/install.log"
    exit 1
fi
export PYTHONPATH=/tmp/site:$PWD/src
step() {  # step <seconds> <log name> <command...>
    local limit=$1 name=$2
    shift 2
    if [ "$limit" = 0 ]; then  # a limit of 0 skips the step (timeout 0 would mean no limit)
        echo "$name: skipped (limit 0)" | tee -a "$OUT/steps.txt"
        return
    fi
    local t0=$SECONDS
    timeout "$limit" "$@" > "$OUT/$name.txt" 2>&1
    echo "$name: exit $? after $((SECONDS - t0)) s" | tee -a "$OUT/steps.txt"
}
step "${T_AGREEMENT:-300}" agreement-mjwarp python3 benchmarks/agreement.py data/agreement-study --backends mjwarp \
    --setting substeps32,solref0.000625,impratio10 --stored mujoco=data/agreement-study/results/mujoco-c-impratio10.json \
    --json "$OUT/agreement-mjwarp.json"
for hand in ${THROUGHPUT_HANDS:-shadow inspire ability}; do  # (THROUGHPUT_HANDS=shadow: a short session)
    step "${T_THROUGHPUT:-90}" "throughput-$hand" python3 benchmarks/mjwarp_throughput.py \
        --hand-dir "data/agreement-study/hands/$hand" --worlds 1024 4096 16384
done
step "${T_POLICY_EVAL:-300}" policy-eval-throughput python3 benchmarks/policy_eval_throughput.py data/agreement-study \
    --hand inspire --episodes 64 256 1024 --backends mujoco mjwarp --max-cpu-episodes 8 --batch 16384 \
    --json "$OUT/policy-eval-throughput.json"
tail -5 "$OUT"/agreement-mjwarp.txt "$OUT"/throughput-*.txt "$OUT"/policy-eval-throughput.txt
