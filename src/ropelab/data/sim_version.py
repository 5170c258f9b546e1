"""Which MuJoCo release made a data set (or a run), checked by every command that reads one.

Physics changes between MuJoCo releases, so a data set records the release and a hash of its
`sim` section (`simulator_record`), and a reader refuses another release unless told to allow
it (`check_simulator`).
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path
from typing import Any

from ropelab.config import config_hash
from ropelab.data.layout import MANIFEST, read_manifest
from ropelab.utils.errors import UserError
from ropelab.utils.log import get_logger

log = get_logger("ropelab.data")


def installed_mujoco() -> str:
    """The MuJoCo release this interpreter runs (the lock pins it; see requirements.lock)."""
    return metadata.version("mujoco")


def simulator_record(sim: dict[str, Any]) -> dict[str, str]:
    """What decides how the rope moves besides the data config: the MuJoCo release (physics
    changes between releases: 4.0.1 -> 4.1.0 moved the golden trajectory by 1e-2 m) and the
    `sim` config section."""
    return {"mujoco": installed_mujoco(), "sim_config_id": config_hash(sim)}


def collected_mujoco(record: dict[str, Any]) -> str | None:
    """The MuJoCo release a manifest (or run.json) was made with; older files name it only
    under `versions`."""
    return (record.get("simulator") or {}).get("mujoco") or record.get("versions", {}).get("mujoco")


def check_simulator(record: dict[str, Any], where: Path | str, allow: bool = False) -> None:
    """UserError when `record` (a manifest or run.json) was made under another MuJoCo release
    than the installed one; with `allow`, a warning instead.

    Mixing releases silently mixes two physics: a model trained on one and evaluated on the
    other is not the measurement the docs describe.
    """
    made, have = collected_mujoco(record), installed_mujoco()
    if made is None or made == have:
        return
    msg = f"{where} was made with MuJoCo {made}, but this install runs MuJoCo {have}"
    if not allow:
        raise UserError(f"{msg}; install the locked versions (scripts/setup.sh), recollect the "
                        "data, or pass --allow-sim-mismatch to use it anyway")
    log.warning(f"{msg}; continuing because of --allow-sim-mismatch")


def describe_simulator(record: dict[str, Any]) -> str:
    """"collected with MuJoCo X, sim config ID" (and the mismatch, if the install differs)."""
    made, have = collected_mujoco(record), installed_mujoco()
    sim_id = (record.get("simulator") or {}).get("sim_config_id", "unrecorded")
    note = "" if made in (None, have) else f"; this install runs MuJoCo {have}: a mismatch"
    return f"collected with MuJoCo {made}, sim config {sim_id}{note}"


def check_dataset_simulator(root: Path, allow: bool = False) -> None:
    """`check_simulator` for data set `root`'s manifest."""
    check_simulator(read_manifest(root), Path(root) / MANIFEST, allow)
