#!/usr/bin/env bash
# One-command install of the OpenMMLab stack and this plugin into the active Python environment.
#
#   bash tools/install.sh [PIP_OPTIONS_FOR_MMCV ...]
#
# Extra arguments go to the mmcv step only, e.g. `--find-links DIR` to take a prebuilt mmcv 2.1.0
# wheel instead of building its ops from source (the long step: see MMCV_BUILD_MINUTES).
# Set PYTHON to choose the interpreter (default: python3 of the active environment).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
tag='[install]'
. tools/prerequisites.sh
pip_install() { "$PY" -m pip install --disable-pip-version-check "$@"; }
# mmcv's ops from source on 2 idle cores (ninja, MAX_JOBS=2): 9 to 12 minutes in the recorded runs;
# 39 minutes beside other jobs (load 4 to 5), 2026-12-15.
MMCV_BUILD_MINUTES='10 to 12'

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

# Where mmcv comes from, decided before anything large is installed, so that a missing compiler
# fails at once: kept (2.1.0 with ops already here), a prebuilt wheel (pip finds one for this
# Python and platform, e.g. with --find-links), or a build of its ops from source.
if "$PY" -c "import mmcv, mmcv._ext; assert mmcv.__version__ == '2.1.0'" 2>/dev/null; then
  mmcv_from=kept
elif pip_install --dry-run --no-deps --only-binary mmcv -r requirements/mmcv.txt "$@" >/dev/null 2>&1; then
  mmcv_from=wheel
else
  require_compiler "$PY"
  mmcv_from=source
fi

# 1. torch: keep the user's own build (CUDA or CPU); install the pinned release only if none is there.
if "$PY" -c "import torch" 2>/dev/null; then
  echo "$tag keeping torch $("$PY" -c 'import torch; print(torch.__version__)')"
else
  step torch
  pip_install -r requirements/torch.txt
fi

# 2. numpy first, so nothing below pulls numpy 2.
step numpy
pip_install 'numpy==1.26.*'

# 3. mmcv 2.1.0 with its compiled ops (mmcv._ext), built against the installed torch.
jobs=${MAX_JOBS:-$(nproc)}
case $mmcv_from in
  kept)
    echo "$tag keeping mmcv 2.1.0 with ops" ;;
  wheel)
    step 'mmcv 2.1.0 from a prebuilt wheel'
    pip_install --only-binary mmcv -r requirements/mmcv.txt "$@" ;;
  source)
    step 'mmcv 2.1.0, its ops built from source'
    echo "$tag the long step: about $MMCV_BUILD_MINUTES minutes on 2 idle cores ($jobs jobs here)"
    pip_install -r requirements/build.txt
    MMCV_WITH_OPS=1 MAX_JOBS=$jobs pip_install --no-build-isolation -r requirements/mmcv.txt "$@" ;;
esac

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
