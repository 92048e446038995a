#!/usr/bin/env bash
# Everything of one warm GPU machine in one device call, for a session with little device
# time left (after ../shared/tools/gpu-warp-prepare's first call put part00 in /tmp/wp):
#   the solver's per-op profile (eager and in-graph), `fillsim bench` with Warp's example,
#   the previous kernels (.basesrv/server, see gpu_v7.sh) on the same card, the CUDA
#   validation tests, then a load run of CLIENTS clients that ends inside the call
#   (LOAD_SECONDS: what is left of the call after the rest, 120-300 s).
# carry: [".gpu/warp.part01", ".whl", ".basesrv"]
set -u
mkdir -p /tmp/wpx && cat /tmp/wp/warp.part00 .gpu/warp.part01 | xz -d | tar -x -C /tmp/wpx || exit 1
export PYTHONPATH=/tmp/wpx PYTHONUNBUFFERED=1 WARP_CACHE_PATH=/tmp/wcache
CALL_S="${CALL_S:-570}" CASES="${CASES:-paper,batch32,1m}"
nvidia-smi --query-gpu=name,clocks.sm,clocks.max.sm --format=csv | tee "$OUT/gpu.txt"
ln -sfn "$PWD/server" fillsim/server
timeout 100 python3 -m fillsim.server.bench.profile --device cuda --cases paper,batch32 \
  2>&1 | grep -v "^Module" | tee "$OUT/profile.log" | tail -40
timeout 120 python3 -m fillsim.cli bench --device cuda --cases "$CASES" --repeats 9 \
  --out "$OUT" 2>&1 | grep -v "^Module" | tee "$OUT/bench.log" | tail -6
if [ -d .basesrv/server ]; then
  mkdir -p "$OUT/base" && ln -sfn "$PWD/.basesrv/server" fillsim/server
  timeout 80 python3 -m fillsim.cli bench --device cuda --cases "$CASES" --repeats 9 \
    --no-reference --out "$OUT/base" 2>&1 | grep -v "^Module" | tee "$OUT/base.log" | tail -5
  ln -sfn "$PWD/server" fillsim/server
fi
FILLSIM_SOLVER_DEVICE=cuda timeout 60 python3 -m pytest -q -p no:cacheprovider tests/solver \
  2>&1 | tee "$OUT/gpu_tests.log" | tail -2
rm -f fillsim/server
# the load run: ~70 s of set-up and tear-down around its clients' seconds
left=$((CALL_S - SECONDS - 70))
secs=$(( left > 300 ? 300 : left ))
echo "load run: ${CLIENTS:-32} clients x ${secs} s (at ${SECONDS} s of the call)"
if [ "$secs" -ge 60 ]; then
  LOAD_NOTES="${secs} s instead of 600: the rest of one device call, all this session had left" \
  SECONDS_RUN="$secs" START_WATCH_S=$((CALL_S - SECONDS)) bash tests/benchmarks/gpu_load.sh start \
    | tail -30
  cp /tmp/loadrun/out/*.json "$OUT/" 2>/dev/null
fi
