"""How close `ropelab.study.estimate` comes to measured studies: estimate vs stages.json, per kind.

Calibrates on this machine (as `ropelab doctor` and `reproduce` do), estimates each finished
study's stages from its saved config.yaml, and compares with the wall time its stages.json
recorded. Run it on the machine that ran the studies, idle. Writes section "estimate" of
docs/benchmarks.md.

    python bench/bench_estimate.py STUDY [STUDY ...]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.common import write_section  # noqa: E402
from ropelab.study import StudyPlan  # noqa: E402
from ropelab.study import estimate as est  # noqa: E402
from ropelab.config import load_config  # noqa: E402
from ropelab.utils.io import read_json  # noqa: E402

KINDS = ("collect", "train", "eval")


def compare(study: Path) -> str:
    """One table row: measured vs estimated minutes per kind of stage and in total."""
    cfg = load_config(study / "config.yaml")
    measured = {k: v["seconds"] for k, v in read_json(study / "stages.json").items()}
    estimated = est.estimate(StudyPlan(cfg), est.calibrate(cfg))
    cells = []
    for kind in (*KINDS, ""):
        m = sum(v for k, v in measured.items() if k.startswith(kind))
        e = sum(v for k, v in estimated.items() if k.startswith(kind) and k in measured)
        cells.append(f"{m / 60:.1f} / {e / 60:.1f} ({e / m:.2f})")
    return f"| `{study.name}` ({cfg.train.precision}) | " + " | ".join(cells) + " |"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("studies", nargs="+", type=Path, help="finished study directories")
    args = p.parse_args()
    lines = ["Measured / estimated minutes of the stages of finished studies (in parentheses: "
             "estimated / measured), the estimate from a fresh calibration on the same "
             "machine (`ropelab.study.estimate`; its FITTED factors were fitted on the bf16 demo of "
             "2026-12-16, so any other row is a held-out check).", "",
             "| study (train precision) | collect | train | eval | total |",
             "|---|---:|---:|---:|---:|"]
    lines += [compare(s) for s in args.studies]
    print("\n".join(lines))
    write_section("estimate", "\n".join(lines))


if __name__ == "__main__":
    main()
