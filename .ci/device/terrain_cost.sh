# Terrain cost, side by side in one call: `wbc_terrain` at its model-derived contact / row sizes, the same
# with the sizes a trained policy uses on the training grid (at most 8 contacts and 53 rows per world,
# Warp CPU, 12 worlds x 10 s), and the flat `wbc_varying_robust`, all from one policy's states.
#   CK=.gpu/ck/wbc_varying_robust_committed.pt LIMIT=400 bash .ci/device/terrain_cost.sh
export LIMIT=${LIMIT:-400}
source .ci/device/lib.sh
: "${CK:?CK=<checkpoint whose states the benchmark replays>}"
i=0
for spec in "wbc_terrain" "wbc_terrain --env nconmax=16 njmax=123" "wbc_varying_robust"; do
  i=$((i+1))
  [ $(left) -lt 70 ] && break
  run cost$i $(( $(left) - 10 )) python scripts/benchmark.py --device cuda --num-envs 4096 --steps 20 --train-split 2 \
    --json --policy $CK --task $spec
  tail -n 1 $OUT/logs/cost$i.log | cut -c1-2500
done
