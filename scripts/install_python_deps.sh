#!/usr/bin/env bash
# Create the venv and install the package. The package's own torch requirement is a plain range
# (GPU-friendly); on a CPU machine that has a CPU wheel of torch on disk we install that wheel in the
# same step, so the resolver does not pull a multi-GB CUDA build.
# The installer is uv (parallel unpack and bytecode compile: about half pip's time on 2 cores, the
# longest part of a fresh clone's `make test` setup), given pip's own configuration (find-links,
# indexes, constraints, certificate) so both resolve against the same sources; if uv cannot be had
# or fails, pip installs as before. ADADEX_INSTALLER=pip forces pip.
set -euo pipefail
VENV="${1:-.venv}"
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
PY="$VENV/bin/python"

wheels=()
if ! "$PY" -c "import torch" 2>/dev/null; then
  cpu_wheel=$(ls /opt/wheels/torch-*+cpu-*.whl 2>/dev/null | head -n1 || true)
  if [ -n "$cpu_wheel" ]; then
    echo "install: torch from the local CPU wheel $cpu_wheel"
    wheels=("$cpu_wheel")
  fi
fi

# pip's value of KEY as pip would use it (a PIP_* environment variable first, then the config files' last), or nothing.
pip_conf() {
  local all env
  all=$("$PY" -m pip config list 2>/dev/null) || return 0
  env=$(sed -n "s/^:env:\.$1='\(.*\)'\$/\1/p" <<<"$all")
  if [ -n "$env" ]; then echo "$env"; else sed -n "s/^[a-z]*\.$1='\(.*\)'\$/\1/p" <<<"$all" | tail -n1; fi
}

install_with_uv() {
  "$PY" -m pip install -q --disable-pip-version-check uv >/dev/null 2>&1 || return 1
  local args=(--python "$PY" --compile-bytecode --index-strategy unsafe-best-match) v
  for v in $(pip_conf find-links); do args+=(--find-links "$v"); done
  for v in $(pip_conf index-url); do args+=(--index-url "$v"); done
  for v in $(pip_conf extra-index-url); do args+=(--extra-index-url "$v"); done
  for v in $(pip_conf constraint); do args+=(--constraint "$v"); done
  v=$(pip_conf cert)
  [ -n "$v" ] && export SSL_CERT_FILE="$v"
  "$VENV/bin/uv" pip install -q "${args[@]}" "${wheels[@]}" -e ".[dev]"
}

if [ "${ADADEX_INSTALLER:-uv}" != pip ] && install_with_uv; then
  exit 0
fi
[ "${ADADEX_INSTALLER:-uv}" = pip ] || echo "install: uv unavailable or failed; installing with pip"
"$PY" -m pip install -q --upgrade pip
"$PY" -m pip install -q "${wheels[@]}" -e ".[dev]"
