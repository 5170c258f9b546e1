#!/usr/bin/env bash
# One-time set-up on a fresh Debian machine: the system libraries headless MuJoCo rendering needs
# (Mesa's EGL with the llvmpipe software renderer, and OSMesa as the fallback), then .venv with
# ropelab installed. Safe to rerun: it installs only what is missing.
set -euo pipefail
cd "$(dirname "$0")/.."

PKGS=(libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 libosmesa6)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages for headless rendering: ${missing[*]}"
  if [ "$(id -u)" -eq 0 ]; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
  else
    sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
  fi
fi

PY=${PYTHON:-python3}
# The CPU build of torch pinned first, so the dependency range below installs nothing bigger;
# override TORCH_SPEC (e.g. TORCH_SPEC=torch on a CUDA machine) to pick another build.
TORCH_SPEC=${TORCH_SPEC:-torch==2.13.0}
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  "$PY" -m venv .venv
fi
if ! .venv/bin/python -c "import ropelab, torch, mujoco, pytest" 2>/dev/null \
   || [ pyproject.toml -nt .venv/.ropelab-installed ]; then
  .venv/bin/python -m pip install -q --upgrade pip 2>&1 | grep -v -i warning || true
  .venv/bin/python -m pip install -q "$TORCH_SPEC" 2>&1 | grep -v -i warning || true
  .venv/bin/python -m pip install -q -e ".[test]" 2>&1 | grep -v -i warning || true
  .venv/bin/python -c "import ropelab, torch, mujoco, pytest"
  touch .venv/.ropelab-installed
fi
