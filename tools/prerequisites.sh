# Prerequisite checks shared by tools/install.sh and tools/run.sh (sourced, not run). Each one
# fails with a single line that says what is missing and how to get it. The caller sets `tag`
# (the prefix of its messages) and runs from the repository root.

fail() { echo "$tag error: $*" >&2; exit 1; }

# require_python PY: PY runs and is within pyproject.toml's requires-python, ">=A.B,<C.D" (read
# there only).
require_python() {
  local range low high have
  range=$(sed -n 's/^requires-python *= *"\(.*\)".*/\1/p' pyproject.toml)
  low=$(sed -n 's/.*>= *\([0-9.]*\).*/\1/p' <<<"$range")
  high=$(sed -n 's/.*< *\([0-9.]*\).*/\1/p' <<<"$range")
  have=$("$1" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null) ||
    fail "no Python '$1': install Python $range or set PYTHON to one"
  if (( ${have%.*} < ${low%.*} || (${have%.*} == ${low%.*} && ${have#*.} < ${low#*.}) )); then
    fail "Python $have ($(command -v "$1")) is too old: this project needs Python $range; install one or set PYTHON to it"
  fi
  if (( ${have%.*} > ${high%.*} || (${have%.*} == ${high%.*} && ${have#*.} >= ${high#*.}) )); then
    fail "Python $have ($(command -v "$1")) is too new: this project needs Python $range (numpy 1.26 has no wheels for it); install one or set PYTHON to it"
  fi
}

# require_space DIR GB: at least GB gigabytes free on DIR's file system (the stack is ~3.2 GB).
require_space() {
  local free_kb
  free_kb=$(df -Pk "$1" | awk 'NR == 2 {print $4}')
  if (( free_kb < $2 * 1024 * 1024 )); then
    fail "no space left: $((free_kb / 1024)) MB free in $1, the OpenMMLab stack needs about $2 GB"
  fi
}

# require_compiler PY: a C++ compiler (torch's extension build uses $CXX, default c++) and the
# Python headers of PY, to build mmcv's ops.
require_compiler() {
  local hint="or pass --find-links DIR with a prebuilt mmcv 2.1.0 wheel for this Python and torch"
  command -v "${CXX:-c++}" >/dev/null ||
    fail "no C++ compiler ('${CXX:-c++}') to build mmcv's ops: install one (Debian/Ubuntu: apt-get install g++) $hint"
  "$1" -c 'import os, sys, sysconfig
sys.exit(not os.path.isfile(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' ||
    fail "no Python headers (Python.h) to build mmcv's ops: install them (Debian/Ubuntu: apt-get install python3-dev) $hint"
}
