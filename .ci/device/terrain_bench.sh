# The cost of the terrain against the plane, and of each broad phase on the box terrain
# (envs/broadphase.py): benchmark.py with the train split at 4096 worlds on a walking policy's
# states, flat wbc_varying_robust first, then wbc_terrain with each broad phase, while LIMIT allows;
# each row with the per-kernel GPU time of 5 eager control steps (--kernel-profile), to say which
# kernels the terrain adds.
#   CK=.gpu/ck/wbc_varying_robust_committed.pt LIMIT=560 bash .ci/device/terrain_bench.sh
source .ci/device/lib.sh
: "${CK:?CK=<checkpoint whose walking states the rows step>}"
bench_row flat wbc_varying_robust
bench_row boxes_nxn wbc_terrain broadphase=nxn
bench_row boxes_sap_tile wbc_terrain broadphase=sap_tile
bench_row boxes_sap_segmented wbc_terrain broadphase=sap_segmented
echo "done, left $(left) s"
