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
# The environment is requirements.lock: every runtime and test dependency at an exact version with
# its hashes, torch's CPU build included. TORCH_SPEC (e.g. TORCH_SPEC=torch==2.13.0 on a CUDA
# machine) installs another torch build instead of the lock's; the rest stays locked.
LOCK=requirements.lock
if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  "$PY" -m venv .venv
fi
stamp=.venv/.ropelab-installed
if ! .venv/bin/python -c "import ropelab, torch, mujoco, pytest" 2>/dev/null \
   || [ "$LOCK" -nt "$stamp" ] || [ pyproject.toml -nt "$stamp" ] \
   || [ "${TORCH_SPEC:-}" != "$(cat .venv/.ropelab-torch-spec 2>/dev/null)" ]; then
  echo "setup: installing $LOCK into .venv${TORCH_SPEC:+ (torch from TORCH_SPEC=$TORCH_SPEC)}"
  pip=(.venv/bin/python -m pip install -qq --disable-pip-version-check)  # -qq: errors only
  if [ -n "${TORCH_SPEC:-}" ]; then
    # The lock without its torch entry (a requirement line and its indented hash lines).
    awk '/^[^ #]/ {skip = ($0 ~ /^torch==/)} !skip' "$LOCK" > .venv/lock-without-torch.txt
    "${pip[@]}" --require-hashes --no-deps -r .venv/lock-without-torch.txt
    "${pip[@]}" "$TORCH_SPEC"
  else
    "${pip[@]}" --require-hashes --no-deps -r "$LOCK"
  fi
  # ropelab itself, built with the lock's setuptools rather than whatever is newest.
  "${pip[@]}" --no-deps --no-build-isolation -e .
  .venv/bin/python -c "import ropelab, torch, mujoco, pytest"
  printf '%s' "${TORCH_SPEC:-}" > .venv/.ropelab-torch-spec
  touch "$stamp"
fi
