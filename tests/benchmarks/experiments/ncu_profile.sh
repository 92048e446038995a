#!/usr/bin/env bash
# Nsight Compute on the paper step's three kernels a substep and batch32's scene-blocks
# step (a device machine has /usr/local/cuda/bin/ncu): occupancy, stall reasons, where the
# warps wait. After gpu-warp-prepare's first call; output in $OUT/ncu_*.txt.
# usage: bash tests/benchmarks/experiments/ncu_profile.sh
set -u
mkdir -p /tmp/wpx && cat /tmp/wp/warp.part00 .gpu/warp.part01 | xz -d | tar -x -C /tmp/wpx
ln -sfn "$PWD/server" fillsim/server
export PYTHONPATH="/tmp/wpx:$PWD" WARP_CACHE_PATH=/tmp/wcache
NCU=/usr/local/cuda/bin/ncu
SECTIONS="--section SpeedOfLight --section Occupancy --section LaunchStats \
  --section WarpStateStats --section SchedulerStats --section MemoryWorkloadAnalysis"
KT=tests/benchmarks/experiments/kernel_times.py
# compile outside the profiler
timeout 120 python3 $KT --cases paper,batch32 --calls 1 > /dev/null 2>&1
# paper: the warm-up's graphs hold a conditional node (the sort), whose kernel nodes ncu
# does not profile; the eager calls after them (29 matching kernels a call): skip the
# first call's first 30, profile 6 (2026-12-25: the 1 170 of a first try passed them all)
# shellcheck disable=SC2086
timeout "${PAPER_S:-200}" $NCU -k regex:"forces_tiled|density_pressure_tiled|finish_then_keys" \
  --launch-skip 30 --launch-count 6 $SECTIONS python3 $KT --cases paper --calls 2 \
  > "$OUT/ncu_paper.txt" 2>&1
echo "paper: rc $? lines $(wc -l < "$OUT/ncu_paper.txt")"
# batch32 as scene blocks: one launch a step (40 warm-up calls)
# shellcheck disable=SC2086
timeout "${BATCH_S:-150}" $NCU -k regex:scene_steps --launch-skip 41 --launch-count 1 $SECTIONS \
  python3 $KT --cases batch32 --calls 1 > "$OUT/ncu_batch32.txt" 2>&1
echo "batch32: rc $? lines $(wc -l < "$OUT/ncu_batch32.txt")"
rm -f fillsim/server
