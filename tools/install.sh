#!/usr/bin/env bash
# One-command install of the OpenMMLab stack and this plugin into the active Python environment.
#
#   bash tools/install.sh [--cpu-ops-only] [PIP_OPTIONS_FOR_MMCV ...]
#
# Extra arguments go to the mmcv step only, e.g. `--find-links DIR` to take a prebuilt mmcv 2.1.0
# wheel instead of building its ops from source (the long step: see MMCV_BUILD_MINUTES). With a
# CUDA build of torch, mmcv's ops are built with CUDA (FORCE_CUDA=1 where no GPU is visible, the
# user's TORCH_CUDA_ARCH_LIST): tools/check_environment.py decides and names what is missing.
# Offline: PIP_NO_INDEX=1 PIP_FIND_LINKS=DIR with a wheelhouse of tools/build_wheelhouse.sh.
# Set PYTHON to choose the interpreter (default: python3 of the active environment).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
tag='[install]'
. tools/prerequisites.sh
# --cpu-ops-only: accept mmcv ops without CUDA beside a CUDA build of torch (a machine that never
# trains on a GPU); every other argument goes to the mmcv step.
cpu_ops_only='' mmcv_args=()
for arg in "$@"; do
  if [ "$arg" = --cpu-ops-only ]; then cpu_ops_only=1; else mmcv_args+=("$arg"); fi
done
pip_install() { "$PY" -m pip install --disable-pip-version-check "$@"; }
# mmcv's CPU ops from source on 2 idle cores (ninja, MAX_JOBS=2), as measured on this project's
# 2-core VMs (docs/install.md); far longer beside other jobs.
MMCV_BUILD_MINUTES='5 to 12'

# Where the time goes: `step NAME` starts a step; `step` alone ends the last one.
times=() name='' start=0
minsec() { if (($1 < 60)); then echo "$1 s"; else echo "$(($1 / 60)) min $(($1 % 60)) s"; fi; }
step() {
  [ -z "$name" ] || times+=("$name: $(minsec $((SECONDS - start)))")
  name=${1:-} start=$SECONDS
  [ -z "$name" ] || echo "$tag $name"
}

require_python "$PY"
require_space "$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')" 4
echo "$tag python: $("$PY" -c 'import sys; print(sys.executable, sys.version.split()[0])')"
step 'pip, wheel'
pip_install --upgrade pip wheel

# 1. torch: keep the user's own build (CUDA or CPU); install the pinned release only if none is
#    there. Either way it must be inside requirements/supported.txt.
if "$PY" -c "import torch" 2>/dev/null; then
  echo "$tag keeping torch $("$PY" -c 'import torch; print(torch.__version__)')"
else
  step torch
  pip_install -r requirements/torch.txt
fi
problem=$("$PY" tools/check_environment.py torch ${cpu_ops_only:+--cpu-ops-only} 2>&1) || fail "$problem"

# 2. numpy first, so nothing below pulls numpy 2.
step numpy
pip_install 'numpy==1.26.*'

# 3. mmcv 2.1.0 with its compiled ops (mmcv._ext), for this torch: kept when usable
#    (tools/check_environment.py decides: with a CUDA torch only CUDA ops of its CUDA), else a
#    prebuilt wheel pip finds (e.g. with --find-links), checked the same way, else built from source.
mmcv_plan() {
  local out
  out=$("$PY" tools/check_environment.py mmcv ${cpu_ops_only:+--cpu-ops-only}) || fail "could not check mmcv"
  eval "$out"
  [ "$action" != refuse ] || fail "$reason"
}
build_mmcv() {  # ARGS: extra pip options
  require_compiler "$PY"
  step 'mmcv 2.1.0, its ops built from source'
  if ((cuda)); then
    echo "$tag building the CUDA ops too (${build_env:-a GPU is visible}): this takes much longer than the CPU-only $MMCV_BUILD_MINUTES minutes"
    [ -z "$note" ] || echo "$tag note: $note"
  else
    echo "$tag the long step: about $MMCV_BUILD_MINUTES minutes on 2 idle cores ($jobs jobs here)"
  fi
  pip_install -r requirements/build.txt
  env MMCV_WITH_OPS=1 MAX_JOBS=$jobs $build_env \
    "$PY" -m pip install --disable-pip-version-check --no-build-isolation "$@" -r requirements/mmcv.txt \
    ${mmcv_args[@]+"${mmcv_args[@]}"}
}
jobs=${MAX_JOBS:-$(nproc)}
mmcv_plan
if [ "$action" = keep ]; then
  echo "$tag keeping mmcv 2.1.0 with $( ((cuda)) && echo CUDA || echo CPU) ops"
else
  echo "$tag mmcv: $reason"
  if pip_install --dry-run --no-deps --only-binary mmcv -r requirements/mmcv.txt \
      ${mmcv_args[@]+"${mmcv_args[@]}"} >/dev/null 2>&1; then
    step 'mmcv 2.1.0 from a prebuilt wheel'
    pip_install --only-binary mmcv -r requirements/mmcv.txt ${mmcv_args[@]+"${mmcv_args[@]}"}
    mmcv_plan
    if [ "$action" != keep ]; then
      echo "$tag the wheel cannot be used here: $reason; building mmcv from source instead"
      build_mmcv --no-binary mmcv --force-reinstall --no-deps
    fi
  else
    build_mmcv
  fi
  mmcv_plan
  [ "$action" = keep ] || fail "mmcv 2.1.0 was installed but cannot be used: $reason"
fi

# 4. The rest of the stack, the plugin (editable, so configs and tools run from this checkout)
#    and the test tools, with the optional deployment runtimes (ONNX Runtime, OpenVINO: their
#    tests skip without them). Restores the runtime setuptools (see requirements/runtime.txt).
step 'mmengine, mmdet, mmdet3d, test tools, deployment runtimes'
pip_install -r requirements/runtime.txt -r requirements/tests.txt -r requirements/deploy.txt
step 'the plugin (editable) and an import check'
pip_install --no-build-isolation --no-deps -e .

"$PY" - <<'PY'
import mmcv, mmdet, mmdet3d, mmengine, torch
import mmcv._ext  # noqa: F401  compiled ops present
import projects.MonoDGP.monodgp  # noqa: F401
print(f'[install] ok: torch {torch.__version__}, mmengine {mmengine.__version__}, '
      f'mmcv {mmcv.__version__}, mmdet {mmdet.__version__}, mmdet3d {mmdet3d.__version__}')
PY
step
echo "$tag time: $(printf '%s; ' "${times[@]}")total $(minsec $SECONDS)"
