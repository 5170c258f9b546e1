#!/usr/bin/env bash
# The GPU check (bench/gpu_check.py), hard-capped at 10 minutes; sets nothing up.
# Arguments go to gpu_check.py (--help lists them). PYTHON overrides the interpreter
# (default: the repository's .venv), e.g. PYTHON=python3 on a machine with its own torch.
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
exec timeout 600 "${PYTHON:-$ROOT/.venv/bin/python}" "$ROOT/bench/gpu_check.py" "$@"
