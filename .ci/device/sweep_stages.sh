# A sweep over two calls of one warm machine (.ci/device/README.md): STAGE=train trains into
# /tmp/NAME within DEADLINE seconds; STAGE=eval (the next call, at once) exports and evaluates it on
# the host's cores. Each call brings back the leaderboard, the evaluations and the newest checkpoint
# of every run in <NAME>_<stage>.tgz, in case the machine goes back in between. NAME (default
# sweep) names the sweep's folder /tmp/NAME, so that one lease trains several sweeps one call each.
# usage: STAGE=train TASKS="wbc_varying_robust" SEEDS=0-3 STEPS=30000000 DEADLINE=540 SWEEP_ARGS="--grid ..." bash .ci/device/sweep_stages.sh
#        STAGE=eval EVAL_ENVS=16 EVAL_WORKERS=8 bash .ci/device/sweep_stages.sh
export LIMIT=${LIMIT:-570}
source .ci/device/lib.sh
STAGE=${STAGE:?train or eval}
NAME=${NAME:-sweep}
if [ "$STAGE" = train ]; then
  run sweep $(( LIMIT - 25 )) python scripts/sweep.py --task ${TASKS:?name the tasks} --seeds ${SEEDS:-0-1} \
    --timesteps ${STEPS:-30000000} --deadline-s ${DEADLINE:-540} --stage train --out /tmp/$NAME ${SWEEP_ARGS:-}
else
  run sweep $(( LIMIT - 25 )) python scripts/sweep.py --resume /tmp/$NAME --stage eval --eval-envs ${EVAL_ENVS:-8} \
    --eval-workers ${EVAL_WORKERS:-16} ${SWEEP_ARGS:-}
fi
tail -30 $OUT/logs/sweep.log
rm -rf /tmp/pack && mkdir -p /tmp/pack
cp /tmp/$NAME/leaderboard.md /tmp/$NAME/leaderboard.json /tmp/$NAME/sweep.json /tmp/pack/ 2>/dev/null
for d in /tmp/$NAME/runs/*; do
  n=$(basename $d); mkdir -p /tmp/pack/runs/$n; m=$(ls -v $d/model_*.pt 2>/dev/null | tail -1)
  [ -n "$m" ] && cp $m /tmp/pack/runs/$n/
  cp -r $d/config.json $d/sweep_run.json $d/init_from.json $d/timing.json $d/eval $d/export $d/*.log /tmp/pack/runs/$n/ 2>/dev/null
done
tar czf $OUT/${NAME}_$STAGE.tgz -C /tmp/pack . && ls -la $OUT
