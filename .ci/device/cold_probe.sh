# Only the cold 10 M-step run with --parallel-compile, for a short budget (.ci/device/README.md).
source .ci/device/lib.sh
run pc_cold_s0 $(( $(left) - 12 )) python scripts/train.py --task wbc_varying --device cuda --seed 0 --parallel-compile --log-dir /tmp/runs/pc_cold_s0
for d in /tmp/runs/*; do [ -f $d/timing.json ] && cp $d/timing.json $OUT/logs/$(basename $d)_timing.json && echo "$(basename $d): $(cat $d/timing.json | tr -d '\n' | cut -c1-500)"; done
tar czf $OUT/runs.tgz --exclude='*.pt' -C /tmp runs 2>/dev/null
echo "done, left $(left) s"
