#!/usr/bin/env bash
# The two commands of README.md: set up if needed, then run the demo or the default test suite.
#
#   bash tools/run.sh demo [INSTALL_OPTIONS ...] [-- DEMO_ARGS ...]     # python tools/demo.py
#   bash tools/run.sh test [INSTALL_OPTIONS ...] [-- PYTEST_ARGS ...]   # python -m pytest
#   bash tools/run.sh test-torch2.1 [INSTALL_OPTIONS ...] [-- PYTEST_ARGS ...]
#
# Uses the active virtual environment, else .venv (created with $PYTHON, default python3), and
# installs into it with tools/install.sh, which gets INSTALL_OPTIONS (e.g. `--find-links DIR`
# with a prebuilt mmcv 2.1.0 wheel), unless the environment is already set up for this checkout.
# test-torch2.1 runs the suite in a second environment, .venv-torch2.1 (never the active one),
# with the oldest supported torch of requirements/torch2.1.txt (a CUDA build on PyPI: its mmcv
# gets CPU ops, --cpu-ops-only).
set -euo pipefail
cd "$(dirname "$0")/.."
tag='[setup]'
. tools/prerequisites.sh

usage="usage: bash tools/run.sh demo|test|test-torch2.1 [INSTALL_OPTIONS ...] [-- ARGS ...]"
venv=.venv torch_req=''
case ${1:-} in
  demo | test) verb=$1; shift ;;
  test-torch2.1) verb=test venv=.venv-torch2.1 torch_req=requirements/torch2.1.txt; shift ;;
  *) echo "$usage" >&2; exit 2 ;;
esac
install_args=()
while (($#)) && [ "$1" != -- ]; do install_args+=("$1"); shift; done
[ "${1:-}" != -- ] || shift  # what follows goes to tools/demo.py or pytest

if [ -z "${VIRTUAL_ENV:-}" ] || [ -n "$torch_req" ]; then
  if [ ! -x $venv/bin/python ]; then
    require_python "${PYTHON:-python3}"
    require_space "$PWD" $([ -n "$torch_req" ] && echo 8 || echo 4)
    echo "$tag creating $venv with $(command -v "${PYTHON:-python3}")"
    "${PYTHON:-python3}" -m venv $venv ||
      { rm -rf $venv; fail "could not create $venv: install Python's venv module (Debian/Ubuntu: apt-get install python3-venv)"; }
  fi
  . $venv/bin/activate
fi

# The stamp is a hash of what the install reads (requirements/, tools/install.sh and its
# tools/check_environment.py, pyproject.toml) and of this checkout's path (the plugin is installed
# editable from it), not the commit id: a commit that changes only code needs no reinstall.
stamp=$VIRTUAL_ENV/.monodgp-install-stamp
key=$(cat requirements/*.txt tools/install.sh tools/check_environment.py pyproject.toml | python -c '
import hashlib, os, sys
print(hashlib.sha256(os.getcwd().encode() + sys.stdin.buffer.read()).hexdigest())')
if [ "$(cat "$stamp" 2>/dev/null)" = "$key" ]; then
  echo "$tag $VIRTUAL_ENV is already set up for this checkout ($stamp): nothing to install"
else
  echo "$tag installing into $VIRTUAL_ENV"
  if [ -n "$torch_req" ]; then
    python -m pip install --disable-pip-version-check -r "$torch_req"
    install_args+=(--cpu-ops-only)
  fi
  PYTHON=python bash tools/install.sh ${install_args[@]+"${install_args[@]}"}
  echo "$key" >"$stamp"
fi

case $verb in
  demo) exec python tools/demo.py "$@" ;;
  test) exec python -m pytest "$@" ;;
esac
