# Prepare a fresh checkout for device calls (.ci/device/README.md), on the development machine:
# the offline bundle in .gpu/part-1 and .gpu/part-2, the extra wheels in .gpu/extra, the listed
# committed checkpoints as warm starts in .gpu/ck/<task>_committed.pt, .gpu/ in .git/info/exclude,
# and the policies' binaries left out of the work tree (git sparse-checkout; undo: `git sparse-checkout
# disable`). A call may carry 64 MiB with the tree: part-2 and .gpu/ck together stay under about 55 MB.
# usage: bash .ci/device/prepare.sh [TASK ...]    (e.g. wbc_deploy wbc10_limits)
set -euo pipefail
cd "$(dirname "$0")/../.."
grep -qx '/.gpu/' .git/info/exclude 2>/dev/null || echo '/.gpu/' >> .git/info/exclude
[ -f .gpu/part-2/unpack.sh ] || bash ../shared/tools/offline-bundle.sh .gpu -- warp-lang==1.19.0 mujoco==4.0.1 \
  mujoco-core==4.0.1 mujoco-warp==4.0.0 rsl-rl-lib==5.5.2 tensordict==0.15.7 pyvers glfw pyopengl gitpython gitdb smmap
mkdir -p .gpu/extra .gpu/ck
ls .gpu/extra/gymnasium-*.whl >/dev/null 2>&1 || python -m pip download -q --no-deps gymnasium==1.2.2 \
  farama-notifications pytest iniconfig pluggy packaging pygments -d .gpu/extra
for task in "$@"; do
  [ -f "policies/$task/checkpoint.pt" ] || { echo "no policies/$task/checkpoint.pt (left out of the tree? git sparse-checkout disable)" >&2; exit 2; }
  cp "policies/$task/checkpoint.pt" ".gpu/ck/${task}_committed.pt"
done
git sparse-checkout set --no-cone '/*' '!/policies/*/*.pt' '!/policies/*/*.onnx' '!/policies/*/*.png' \
  '!/policies/*/*/*.png' '!/docs/figures/'
du -sh .gpu/* | sed 's/^/  /'
echo "tracked tree in the work tree: $(git ls-files -z | xargs -0 du -cb 2>/dev/null | tail -1 | cut -f1) bytes"
