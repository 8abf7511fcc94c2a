#!/usr/bin/env bash
# One-command install of the OpenMMLab stack and this plugin into the active Python environment.
#
#   bash tools/install.sh [PIP_OPTIONS_FOR_MMCV ...]
#
# Extra arguments go to the mmcv step only, e.g. `--find-links DIR` to take a prebuilt mmcv 2.1.0
# wheel instead of building its ops from source (about 9 minutes on 2 cores).
# Set PYTHON to choose the interpreter (default: python3 of the active environment).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
pip_install() { "$PY" -m pip install --disable-pip-version-check "$@"; }

echo "[install] python: $("$PY" -c 'import sys; print(sys.executable, sys.version.split()[0])')"
pip_install --upgrade pip wheel

# 1. torch: keep the user's own build (CUDA or CPU); install the pinned release only if none is there.
if "$PY" -c "import torch" 2>/dev/null; then
  echo "[install] keeping torch $("$PY" -c 'import torch; print(torch.__version__)')"
else
  pip_install -r requirements/torch.txt
fi

# 2. numpy first, so nothing below pulls numpy 2.
pip_install 'numpy==1.26.*'

# 3. mmcv 2.1.0 with its compiled ops (mmcv._ext), built against the installed torch.
if "$PY" -c "import mmcv, mmcv._ext; assert mmcv.__version__ == '2.1.0'" 2>/dev/null; then
  echo "[install] keeping mmcv 2.1.0 with ops"
else
  pip_install -r requirements/build.txt
  MMCV_WITH_OPS=1 MAX_JOBS=${MAX_JOBS:-$(nproc)} \
    pip_install --no-build-isolation -r requirements/mmcv.txt "$@"
fi

# 4. The rest of the stack, the plugin (editable, so configs and tools run from this checkout)
#    and the test tools. Restores the runtime setuptools (see requirements/runtime.txt).
pip_install -r requirements/runtime.txt -r requirements/tests.txt
pip_install --no-build-isolation --no-deps -e .

"$PY" - <<'PY'
import mmcv, mmdet, mmdet3d, mmengine, torch
import mmcv._ext  # noqa: F401  compiled ops present
import projects.MonoDGP.monodgp  # noqa: F401
print(f'[install] ok: torch {torch.__version__}, mmengine {mmengine.__version__}, '
      f'mmcv {mmcv.__version__}, mmdet {mmdet.__version__}, mmdet3d {mmdet3d.__version__}')
PY
