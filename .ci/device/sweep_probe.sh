# One sweep in one device call (.ci/device/README.md): train TASKS x SEEDS within DEADLINE seconds,
# export and evaluate every run on the host's CPU cores, bring back the leaderboard, the evaluations
# and the newest checkpoint of every run (no TensorBoard events).
# usage: TASKS="wbc_varying_robust sym6_robust" SEEDS=0-1 STEPS=30000000 DEADLINE=420 bash .ci/device/sweep_probe.sh
source .ci/device/lib.sh
TASKS=${TASKS:?name the tasks} SEEDS=${SEEDS:-0-1} STEPS=${STEPS:-30000000} DEADLINE=${DEADLINE:-420}
run sweep $(( LIMIT - 20 )) python scripts/sweep.py --task $TASKS --seeds $SEEDS --timesteps $STEPS \
  --deadline-s $DEADLINE --eval-envs ${EVAL_ENVS:-16} --out /tmp/sweep ${SWEEP_ARGS:-}
tail -40 $OUT/logs/sweep.log
cp /tmp/sweep/leaderboard.md /tmp/sweep/leaderboard.json $OUT/ 2>/dev/null
mkdir -p /tmp/pack && for d in /tmp/sweep/runs/*; do
  n=$(basename $d); mkdir -p /tmp/pack/$n; m=$(ls -v $d/model_*.pt 2>/dev/null | tail -1)
  [ -n "$m" ] && cp $m /tmp/pack/$n/; cp -r $d/config.json $d/sweep_run.json $d/eval $d/export /tmp/pack/$n/ 2>/dev/null
done
tar czf $OUT/sweep.tgz -C /tmp/pack . && ls -la $OUT
