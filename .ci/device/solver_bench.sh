# What the randomization costs and what a solver-iteration cap buys back (issue: robust policies,
# <= 5 % of training throughput): benchmark.py rows (lib.sh bench_row) for wbc_varying on its
# committed policy's states, then wbc_varying_robust on its own, uncapped and with
# EnvConfig.solver_iterations 3 and 2, while LIMIT allows.
#   CK=.gpu/ck/wbc_varying_robust_committed.pt CK_NOMINAL=.gpu/ck/wbc_varying_committed.pt \
#     LIMIT=560 bash .ci/device/solver_bench.sh
source .ci/device/lib.sh
: "${CK:?CK=<wbc_varying_robust checkpoint>}" "${CK_NOMINAL:?CK_NOMINAL=<wbc_varying checkpoint>}"
CK=$CK_NOMINAL bench_row nominal wbc_varying
bench_row robust wbc_varying_robust
bench_row robust_iters3 wbc_varying_robust solver_iterations=3
bench_row robust_iters2 wbc_varying_robust solver_iterations=2
echo "done, left $(left) s"
