# Cold 10 M-step run with --parallel-compile, CUDA tests, warm run, serial cold run (.ci/device/README.md).
source .ci/device/lib.sh
run pc_cold_s0 260 python scripts/train.py --task wbc_varying --device cuda --seed 0 --parallel-compile --log-dir /tmp/runs/pc_cold_s0
if [ $(left) -gt 90 ]; then
  run pytest_cuda $(( $(left) > 150 ? 120 : $(left) - 20 )) python -m pytest -q tests -k cuda -p no:cacheprovider
fi
if [ $(left) -gt 130 ]; then
  run warm_s1 $(( $(left) - 15 )) python scripts/train.py --task wbc_varying --device cuda --seed 1 --parallel-compile --log-dir /tmp/runs/warm_s1
fi
if [ $(left) -gt 200 ]; then
  WARP_CACHE_PATH=/tmp/wc_serial run serial_cold_s0 $(( $(left) - 15 )) python scripts/train.py --task wbc_varying --device cuda --seed 0 --log-dir /tmp/runs/serial_cold_s0
fi
collect_runs
mkdir -p $OUT/models
for r in pc_cold_s0 warm_s1 serial_cold_s0; do m=$(ls -v /tmp/runs/$r/model_*.pt 2>/dev/null | tail -1); [ -n "$m" ] && cp $m $OUT/models/${r}_$(basename $m); done
echo "done, left $(left) s"
