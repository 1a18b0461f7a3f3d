#!/usr/bin/env bash
# Every GPU figure of BENCHMARKS.md in one run, most important first; each step has its own time limit so a
# slow one cannot starve the rest, and each writes its JSON as soon as it has it.
#
#   bash tools/gpu_benchmarks.sh OUT_DIR [DEVICE [STEP ...]]   # DEVICE defaults to cuda:0; STEPs: some of
#                # sim cuda_tests metrics scene datagen (the default set), sim_moving sim_variants sim_cells rollout
#                # (on request)
#
# The default limits add up to 790 s, more than one 10-minute device call: run `sim cuda_tests metrics scene`
# (390 s) and `datagen` (400 s: a warm-up stroke, then 3 units of 32 strokes at paper scale, so the units'
# pipelining around the solver shows) as two calls on the warm machine; `sim_moving` (the solver with most of
# the hair moving, register caps compared; 300 s), `sim_variants` (the split sweep and full-width contact
# cells against the defaults; 300 s), `sim_cells` (contact cell widths over batch sizes around
# `contacts.CUDA_FULL_CELLS_FROM`, the hair moving; 300 s) and `rollout` (where a 32-world dataset unit's time goes;
# 300 s) as one call each. On a cold Warp kernel cache the first steps also pay for compiling the solver
# module and MuJoCo Warp's smooth dynamics.
#
# The device machine's Python has torch but none of the simulator's packages: carry them as wheels, e.g. in
# this workplace `../shared/tools/gpu-wheels prepare ruckig==0.19.4 mink==1.3.0 qpsolvers daqp zarr==3.1.6
# numcodecs donfig crc32c google-crc32c` (warp-lang and MuJoCo are its defaults; `datagen` needs the robot
# stack's mink and the shards' zarr with its codecs).
set -u
out=${1:?usage: tools/gpu_benchmarks.sh OUT_DIR [DEVICE]}
device=${2:-cuda:0}
shift $(( $# < 2 ? $# : 2 ))
steps=" ${*:-sim cuda_tests metrics scene datagen} "
mkdir -p "$out"
py=${PYTHON:-python3}

source "$(dirname "${BASH_SOURCE[0]}")/gpu_steps.sh"

nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv >"$out/gpu.txt" 2>&1
step sim 120 "$py" tools/bench_sim.py --device "$device" --preset paper --worlds 1 8 32 --steps 10 \
    --json "$out/bench_sim.json"
step cuda_tests 90 "$py" -m pytest -q -p no:cacheprovider -m cuda tests
step metrics 60 "$py" tools/bench_metrics.py --device "${device%%:*}" --warmup 1 --repeats 5 \
    --json "$out/bench_metrics.json"
step scene 120 "$py" tools/bench_scene.py --device "$device" --worlds 1 8 32 --steps 50 --json "$out/bench_scene.json"
step sim_moving 300 "$py" tools/bench_sim.py --device "$device" --preset paper --worlds 1 32 --steps 5 \
    --from-step 150 --solve-registers 0 96 80 64 --json "$out/bench_sim_moving.json"
step sim_variants 300 "$py" tools/bench_sim.py --device "$device" --preset paper --worlds 1 32 --steps 5 --graph on \
    --split-sweep off on --contact-cells 1 2 --json "$out/bench_sim_variants.json"
step sim_cells 300 "$py" tools/bench_sim.py --device "$device" --preset paper --worlds 1 2 4 8 --steps 5 --graph on \
    --from-step 150 --contact-cells 1 2 --json "$out/bench_sim_cells.json"
step rollout 300 "$py" tools/profile_rollout.py --device "$device" --preset paper --worlds 32 --at 100 300 500 \
    --json "$out/profile_rollout.json"
step datagen 400 "$py" tools/bench_datagen.py --device "$device" --preset paper --worlds 32 --strokes-per-world 1 \
    --motions 96 --progress --json "$out/bench_datagen.json"
