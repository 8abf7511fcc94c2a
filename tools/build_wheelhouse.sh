#!/usr/bin/env bash
# A wheelhouse for installing on a machine without internet (a GPU node of a cluster, say).
#
#   bash tools/build_wheelhouse.sh DIR [--cpu-ops-only] [--dry-run]
#
# Run it on a connected machine with the offline machine's Python, the torch build it will use
# (a CUDA one for GPU training) and, for CUDA ops, the CUDA toolkit of that torch (nvcc; set
# TORCH_CUDA_ARCH_LIST to the GPUs' architectures, e.g. "8.0;9.0"). It writes into DIR the wheels
# of every requirement (pip, the build tools, the OpenMMLab stack, the test tools, the runtimes)
# and an mmcv 2.1.0 wheel built for this torch, with CUDA where tools/check_environment.py says
# so. torch itself is not included: the offline machine keeps its own, or add its wheel to DIR.
# Then, on the offline machine, in its environment with that torch:
#
#   PIP_NO_INDEX=1 PIP_FIND_LINKS=DIR bash tools/install.sh
#
# --dry-run prints the commands instead of running them.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
tag='[wheelhouse]'
. tools/prerequisites.sh
usage="usage: bash tools/build_wheelhouse.sh DIR [--cpu-ops-only] [--dry-run]"
dir='' cpu_ops_only='' dry_run=''
for arg in "$@"; do
  case $arg in
    --cpu-ops-only) cpu_ops_only=1 ;;
    --dry-run) dry_run=1 ;;
    -*) echo "$usage" >&2; exit 2 ;;
    *) [ -z "$dir" ] || { echo "$usage" >&2; exit 2; }; dir=$arg ;;
  esac
done
[ -n "$dir" ] || { echo "$usage" >&2; exit 2; }
run() { if [ -n "$dry_run" ]; then echo "$*"; else "$@"; fi; }

require_python "$PY"
"$PY" -c 'import torch' 2>/dev/null ||
  fail "no torch in $("$PY" -c 'import sys; print(sys.prefix)'): install the torch the offline machine will use first"
eval "$("$PY" tools/check_environment.py wheel ${cpu_ops_only:+--cpu-ops-only})"
[ "$action" != refuse ] || fail "$reason"
[ -z "$note" ] || echo "$tag note: $note"
mkdir -p "$dir"
echo "$tag the requirements' wheels into $dir"
run "$PY" -m pip download --disable-pip-version-check -d "$dir" pip wheel 'numpy==1.26.*' \
  -r requirements/build.txt -r requirements/runtime.txt -r requirements/tests.txt \
  -r requirements/deploy.txt
echo "$tag an mmcv 2.1.0 wheel for torch $("$PY" -c 'import torch; print(torch.__version__)') ($( ((cuda)) && echo 'CUDA' || echo 'CPU') ops)"
run "$PY" -m pip install --disable-pip-version-check -r requirements/build.txt
run env MMCV_WITH_OPS=1 MAX_JOBS="${MAX_JOBS:-$(nproc)}" $build_env \
  "$PY" -m pip wheel --disable-pip-version-check --no-build-isolation --no-deps --no-binary mmcv \
  -w "$dir" -r requirements/mmcv.txt
# the build tools' setuptools is older than what the runtime needs (requirements/runtime.txt)
run "$PY" -m pip install --disable-pip-version-check "$(grep -o '^setuptools[^ ]*' requirements/runtime.txt)"
echo "$tag done: on the offline machine, PIP_NO_INDEX=1 PIP_FIND_LINKS=$dir bash tools/install.sh"
