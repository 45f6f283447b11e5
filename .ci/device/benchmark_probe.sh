# benchmark.py with the train split at 4096 worlds, then the scaling rows (.ci/device/README.md).
source .ci/device/lib.sh
run bench4096 $(( $(left) / 2 )) python scripts/benchmark.py --device cuda --num-envs 4096 --compare-humanoid --steps 60 --train-split 3 --task wbc_varying --json
cp $OUT/logs/bench4096.log $OUT/logs/bench4096.json.txt
if [ $(left) -gt 60 ]; then
  run benchscale $(( $(left) - 10 )) python scripts/benchmark.py --device cuda --num-envs 8192,16384,1024 --compare-humanoid --steps 40 --task wbc_varying --json
fi
echo "done, left $(left) s"
