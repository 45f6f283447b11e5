# Two sweeps side by side on one card, each its own sweep.py process (20 s apart), training only, then
# their newest checkpoints, leaderboards and logs back in 15 MB pieces of pair_<MODE>.tgz (a file of $OUT
# over about 16 MB does not come back). Evaluate them later (`sweep --resume DIR --stage eval`).
#   MODE=new A="--task T1 --seeds 0-1 ... --out /tmp/a" B="--task T2 ... --out /tmp/b" bash .ci/device/sweep_pair.sh
#   MODE=resume A="--resume /tmp/a" B="--resume /tmp/b" bash .ci/device/sweep_pair.sh   (the next call, same machine)
# A and B are word-split without globbing, so --grid values in brackets pass through unchanged.
set -f
export LIMIT=${LIMIT:-560}
source .ci/device/lib.sh
: "${MODE:?MODE=new|resume}" "${A:?sweep arguments of the first sweep}" "${B:?sweep arguments of the second sweep}"
D=$(( $(left) - 50 ))
echo "deadline $D s, mode $MODE"
run a_$MODE $(( D + 30 )) python scripts/sweep.py $A --stage train --deadline-s $D &
sleep 20
run b_$MODE $(( D + 10 )) python scripts/sweep.py $B --stage train --deadline-s $(( D - 20 )) &
wait
outs=$(printf '%s\n' $A $B | grep -A1 -x -e --out -e --resume | grep -v -x -e --out -e --resume -e --)
set +f
for s in $outs; do
  for d in $s/runs/*; do
    newest=$(ls -v $d/model_*.pt 2>/dev/null | tail -1)
    for f in $d/model_*.pt; do [ "$f" != "$newest" ] && rm -f "$f"; done
    echo "$(basename $d): ${newest:-no checkpoint}"
  done
done
tail -n 4 $OUT/logs/a_$MODE.log $OUT/logs/b_$MODE.log | cut -c1-300
tar czf /tmp/pair_$MODE.tgz --exclude='events.*' $outs 2>/dev/null && split -b 15000000 /tmp/pair_$MODE.tgz $OUT/pair_$MODE.tgz.part
ls -la $OUT
