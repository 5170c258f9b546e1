"""What the study tests share (a helper module, so that no test imports another test module):
the smoke study with overrides, and the overrides of the smallest one."""

from __future__ import annotations

from pathlib import Path

import pytest

from ropelab.stages import run_reproduce

# The smallest real study: one method, one controller, no DR.
TINY = ["study.methods=[cfm]", "study.controllers=[noop]", "study.dr=false",
        "eval.goals=[90,random]", "eval.workers=1", "data.workers=1"]


def smoke_study(tmp_path_factory: pytest.TempPathFactory, name: str,
                overrides: list[str]) -> Path:
    """`ropelab reproduce --profile smoke` with `overrides` into a new directory."""
    out = tmp_path_factory.mktemp(name)
    run_reproduce("smoke", out, overrides)
    return out
