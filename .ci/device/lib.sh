# Shared helpers of the device probes (.ci/device/README.md): unpack the offline bundle, run() and left().
set -u
export PYTHONUNBUFFERED=1
T0=$(date +%s)
LIMIT=${LIMIT:-560}
if [ ! -d /tmp/site/warp ]; then
  t=$(date +%s)
  bash .gpu/part-2/unpack.sh /tmp/site /root/bundle/piece.00 .gpu/part-2/piece.01 >/dev/null 2>&1 || echo "UNPACK FAILED"
  # a subshell with globbing on: a caller's \`set -f\` (for --grid values in brackets) would leave *.whl unexpanded
  (set +f; pip install -q --no-index --no-deps --no-compile --target /tmp/site .gpu/extra/*.whl >/dev/null 2>&1) || echo "EXTRA INSTALL FAILED"
  echo "unpacked in $(( $(date +%s) - t )) s"
fi
export PYTHONPATH=/tmp/site:$PWD
mkdir -p $OUT/logs
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
left() { echo $(( LIMIT - ($(date +%s) - T0) )); }
run() {
  local name=$1 to=$2; shift 2
  local t=$(date +%s)
  timeout -s INT $to "$@" > $OUT/logs/$name.log 2>&1
  local rc=$?
  echo "== $name rc=$rc $(( $(date +%s) - t )) s, left $(left) s"
  grep -E "warp_humanoid:|\[train\] wall|\[train\] task|Error|error:|passed|failed|skipped" $OUT/logs/$name.log | tail -25 | cut -c1-300
  echo "   (compiled) lines: $(grep -c '(compiled)' $OUT/logs/$name.log)"
}
# Bring back what the runs under /tmp/runs wrote: each timing.json (also echoed), and the run
# directories without checkpoints.
collect_runs() {
  for d in /tmp/runs/*; do [ -f $d/timing.json ] && cp $d/timing.json $OUT/logs/$(basename $d)_timing.json && echo "$(basename $d): $(cat $d/timing.json | tr -d '\n' | cut -c1-500)"; done
  tar czf $OUT/runs.tgz --exclude='*.pt' -C /tmp runs 2>/dev/null
}
# One benchmark.py row at 4096 worlds on the walking states of checkpoint $CK, with the train split
# and the per-kernel profile, while more than 90 s of LIMIT are left: bench_row NAME TASK [ENV OVERRIDES]
bench_row() {
  local name=$1 task=$2; shift 2
  [ $(left) -gt 90 ] || { echo "skipped $name: $(left) s left"; return; }
  run $name $(( $(left) - 20 )) python scripts/benchmark.py --device cuda --num-envs 4096 --steps 20 --train-split 2 \
    --kernel-profile 5 --json --policy $CK --task $task ${@:+--env "$@"}
}
