#!/usr/bin/env bash
# Create the venv and install the package. The package's own torch requirement is a plain range
# (GPU-friendly); on a CPU machine that has a CPU wheel of torch on disk we install that first, so
# pip does not pull a multi-GB CUDA build.
set -euo pipefail
VENV="${1:-.venv}"
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
PY="$VENV/bin/python"
"$PY" -m pip install -q --upgrade pip
if ! "$PY" -c "import torch" 2>/dev/null; then
  cpu_wheel=$(ls /opt/wheels/torch-*+cpu-*.whl 2>/dev/null | head -n1 || true)
  if [ -n "$cpu_wheel" ]; then
    echo "install: torch from the local CPU wheel $cpu_wheel"
    "$PY" -m pip install -q "$cpu_wheel"
  fi
fi
"$PY" -m pip install -q -e ".[dev]"
