# Only the cold 10 M-step run with --parallel-compile, for a short budget (.ci/device/README.md).
source .ci/device/lib.sh
run pc_cold_s0 $(( $(left) - 12 )) python scripts/train.py --task wbc_varying --device cuda --seed 0 --parallel-compile --log-dir /tmp/runs/pc_cold_s0
collect_runs
echo "done, left $(left) s"
