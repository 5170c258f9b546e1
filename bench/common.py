"""Shared benchmark plumbing: timing, the machine description, and docs/benchmarks.md sections.

Each bench script owns one section of docs/benchmarks.md, delimited by HTML comments, and
replaces only that section, so scripts can be rerun independently.
"""

from __future__ import annotations

import os
import platform
import re
import shlex
import sys
import time
from collections.abc import Callable
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"
HEADER = (
    "# Benchmarks\n\n"
    "Every number here was written by a script in `bench/`; each section names the machine and\n"
    "the exact command. Speed-ups are ratios against a baseline measured in the same run.\n"
)


def machine() -> str:
    """One line describing this machine: CPU model, core count, OS, Python, torch."""
    from importlib import metadata

    from ropelab.utils.device import cpu_features, cpu_model

    try:
        import torch

        tv = f", torch {torch.__version__}"
    except ImportError:
        tv = ""
    features = ", ".join(cpu_features()) or "no AVX2"
    return f"{cpu_model()} ({features}), {os.cpu_count()} cores, {platform.system()} " \
           f"{platform.release()}, Python {platform.python_version()}{tv}, " \
           f"MuJoCo {metadata.version('mujoco')}"


def command() -> str:
    """The command line that ran this benchmark."""
    return "python " + " ".join(shlex.quote(a) for a in sys.argv)


def timeit(fn: Callable[[], object], repeat: int = 5, warmup: int = 1) -> float:
    """Median wall seconds of `fn()` over `repeat` runs after `warmup` runs."""
    from ropelab.utils.timing import median_seconds

    return median_seconds(fn, repeat, warmup)


def write_section(name: str, markdown: str) -> None:
    """Replace (or append) section `name` of docs/benchmarks.md with `markdown`.

    The section gets the machine, the command and the date prepended automatically.
    """
    from ropelab.utils.io import atomic_write

    stamp = time.strftime("%Y-%m-%d")
    body = (f"<!-- begin {name} -->\n{markdown.rstrip()}\n\n"
            f"Machine: {machine()}. Command: `{command()}`. Date: {stamp}.\n<!-- end {name} -->")
    text = DOC.read_text() if DOC.exists() else HEADER
    pattern = re.compile(rf"<!-- begin {re.escape(name)} -->.*?<!-- end {re.escape(name)} -->",
                         re.S)
    text = pattern.sub(lambda _: body, text) if pattern.search(text) else text.rstrip() + \
        "\n\n" + body + "\n"
    with atomic_write(DOC, "w") as f:
        f.write(text)
