#!/usr/bin/env bash
# Install mitrack and everything it needs on a fresh Debian/Ubuntu machine (root or sudo).
#
# Dr.Jit 1.5 aborts with the stock LLVM 15 on AVX-512 CPUs and refuses LLVM 14, so LLVM 19
# is installed from the distribution (mitrack.render.backend finds it and sets DRJIT_LIBLLVM_PATH).
set -euo pipefail
cd "$(dirname "$0")/.."

have_llvm() { python3 - <<'PY' 2>/dev/null
import sys
sys.path.insert(0, ".")
from mitrack.render.backend import find_llvm
sys.exit(0 if find_llvm() else 1)
PY
}

if ! have_llvm; then
    SUDO=""
    if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
    echo "mitrack install: installing libllvm19 (needed by Dr.Jit's CPU backend)"
    $SUDO apt-get update -qq
    $SUDO apt-get install -y -qq libllvm19 >/dev/null
fi
# Headless Chromium opens report.html in tests/test_report_browser.py (Debian's chromium package).
if [ ! -x /usr/bin/chromium ]; then
    SUDO=""
    if [ "$(id -u)" != 0 ]; then SUDO="sudo"; fi
    echo "mitrack install: installing chromium (the report's browser test)"
    $SUDO apt-get update -qq
    $SUDO apt-get install -y -qq chromium >/dev/null
fi
have_llvm || { echo "mitrack install: no usable libLLVM (>= 16) after installing libllvm19" >&2; exit 1; }

python3 -m pip install --quiet --upgrade pip >/dev/null 2>&1 || true
python3 -m pip install --quiet -e ".[test]"
python3 -c "from mitrack.render import backend; backend.init(); print('mitrack install: backend', backend.describe())"
