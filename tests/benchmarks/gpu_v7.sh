#!/usr/bin/env bash
# Device call 3 after `gpu_load.sh start` (same warm machine, Warp in /tmp/wpx, wheels in
# /tmp/site): wait for the load run, then the solver on the idle card: the benchmark with
# Warp's example, the previous kernels (.basesrv/server: `git archive <base> server | tar -x
# -C .basesrv`, this commit's bench/ copied in) on the same card, and the CUDA tests.
# carry: [".basesrv"]
set -u
bash tests/benchmarks/gpu_load.sh wait | tail -25
export PYTHONPATH=/tmp/wpx PYTHONUNBUFFERED=1 WARP_CACHE_PATH=/tmp/wcache
CASES="${CASES:-paper,batch32,1m}"
ln -sfn "$PWD/server" fillsim/server
timeout 150 python3 -m fillsim.cli bench --device cuda --cases "$CASES" --repeats 9 \
  --out "$OUT" 2>&1 | grep -v "^Module" | tee "$OUT/bench.log" | tail -6
mkdir -p "$OUT/base"
ln -sfn "$PWD/.basesrv/server" fillsim/server
timeout 100 python3 -m fillsim.cli bench --device cuda --cases "$CASES" --repeats 9 \
  --no-reference --out "$OUT/base" 2>&1 | grep -v "^Module" | tee "$OUT/base.log" | tail -5
ln -sfn "$PWD/server" fillsim/server
FILLSIM_SOLVER_DEVICE=cuda timeout 100 python3 -m pytest -q -p no:cacheprovider tests/solver \
  2>&1 | tee "$OUT/gpu_tests.log" | tail -3
