#!/usr/bin/env bash
# The simulator of this checkout against another source tree (e.g. a branch), on one warm GPU machine:
# bench_sim at paper scale (B = 1, 32) on each, the other's CUDA solver tests, the metrics benchmark, then
# this checkout's CUDA solver tests; each step time-limited, in that order. Run from the repository root:
#
#   mkdir other && git archive BRANCH hairbot tools models tests pyproject.toml | tar -x -C other/
#   bash tools/compare_sim_gpu.sh other OUT_DIR
#   WORLDS="1" STEPS="this_sim other_sim" bash tools/compare_sim_gpu.sh other OUT_DIR   # less device time
#   SIM_ARGS="--sleep on off" bash tools/compare_sim_gpu.sh other OUT_DIR                # more bench_sim options
#   SIM_LIMIT=280 ...                                                                      # bench_sim's limit, s
#
# `other` must be an untracked (or carried) folder: the device copies only this working tree.
set -u
other=$(cd "${1:?usage: tools/compare_sim_gpu.sh OTHER_SRC_DIR OUT_DIR}" && pwd)
out=${2:?usage: tools/compare_sim_gpu.sh OTHER_SRC_DIR OUT_DIR}
mkdir -p "$out"
out=$(cd "$out" && pwd)
root=$PWD
py=${PYTHON:-python3}
site=${SITE:-/tmp/site}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv >"$out/gpu.txt" 2>&1

source "$(dirname "${BASH_SOURCE[0]}")/gpu_steps.sh"

steps=" ${STEPS:-this_sim other_sim other_tests metrics this_tests} "
read -r -a worlds <<<"${WORLDS:-1 32}"
read -r -a sim_args <<<"${SIM_ARGS:-}"
sim=(tools/bench_sim.py --device cuda:0 --preset paper --worlds "${worlds[@]}" --steps 10 "${sim_args[@]}")
tests=(-m pytest -q -p no:cacheprovider -m cuda tests)
limit=${SIM_LIMIT:-180}
step this_sim "$limit" "$py" "${sim[@]}" --json "$out/this_sim.json"
cd "$other"
PYTHONPATH=$site:$other step other_sim "$limit" "$py" "${sim[@]}" --json "$out/other_sim.json"
PYTHONPATH=$site:$other step other_tests 90 "$py" "${tests[@]}"
cd "$root"
step metrics 60 "$py" tools/bench_metrics.py --device cuda --warmup 1 --repeats 5 --json "$out/bench_metrics.json"
step this_tests 90 "$py" "${tests[@]}"
