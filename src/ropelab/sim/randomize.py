"""Domain randomization as free functions: draw parameters from a Generator, apply them.

`draw_dr(rcfg, rng)` returns a JSON-able dict (stored per trajectory in the data set);
`apply_dr(model, base_model, params)` first restores every randomized field from the untouched
`base_model`, then applies `params` (None: just restore), so an evaluation episode drawn under
DR can be replayed exactly. Ranges are `RandomizationConfig`'s (CFM's rope_dr.py where it has
them). Visual: light direction/position/intensity, ambient, specular, rope and table colours,
table texture and its scale, camera position. Physical: friction, damping, mass, inertia.

The rope mask stays CFM's "all channels > 150" under DR (see actions.py) because the draws
are kept inside colour and brightness bands, constants below: the rope's channels stay
>= ROPE_MIN_CHANNEL, the table's <= TABLE_MAX_CHANNEL, and the light levels are rescaled so
that a rope pixel lit at ROPE_EDGE_COS is still above the threshold while the fully lit table
stays below it.
"""

from __future__ import annotations


from ropelab.sim import backend  # noqa: F401  (first: picks the GL backend before mujoco loads)

import mujoco
import numpy as np

from ropelab.config import RandomizationConfig, SimConfig
from ropelab.sim import scene

ROPE_MIN_CHANNEL = 0.72  # rope colour channels are clipped to [this, 1]
TABLE_MAX_CHANNEL = 0.42  # table colour is scaled down so no channel exceeds this
# Brightness factor F = ambient + diffuse * cos(angle to the light). Rope: the pixels nearest
# each cross-section's axis face the camera within ~36 degrees; with the light tilted by DR
# up to ~8 degrees more, cos >= 0.7. Bounds (threshold 150/255 = 0.588):
#   rope  ROPE_MIN_CHANNEL * (ambient + ROPE_EDGE_COS * diffuse) >= 0.72 * 0.9  = 0.65 > 0.588
#   table TABLE_MAX_CHANNEL * (ambient + diffuse)                <= 0.42 * 1.35 = 0.57 < 0.588
# The band is always reachable: (a + d) / (a + 0.7 d) <= 1 / 0.7 < 1.35 / 0.9, so scaling up
# to ROPE_LIGHT_MIN never pushes the table past TABLE_LIGHT_MAX.
ROPE_EDGE_COS = 0.7
ROPE_LIGHT_MIN = 0.9
TABLE_LIGHT_MAX = 1.35
_TEXREPEAT_RANGE = (1.0, 8.0)  # texture tiles across the table
_MIN_MASS_KG = 1e-4  # clip: jittered masses and inertias stay positive
_MIN_INERTIA = 1e-9  # kg m^2


def draw_dr(rcfg: RandomizationConfig, rng: np.random.Generator,
            n_links: int = SimConfig().n_links) -> dict:
    """One trajectory's DR parameters (JSON-able), drawn from `rng` only.

    Physical parameters are deltas on the base model's values (applied, and clipped to stay
    physical, by `apply_dr`), so the same dict means the same thing for any base friction.
    Ambient jitter acts on the headlight's ambient term, diffuse and specular on the top
    light. `light_pos` is drawn and applied as in CFM, but the top light is directional, so
    only its direction changes the image.
    """
    def jitter(base: np.ndarray | float, amount: float | np.ndarray, size=None) -> np.ndarray:
        return np.asarray(base) + rng.uniform(-1.0, 1.0, size=size) * np.asarray(amount)

    n = n_links
    light_dir = jitter(np.array([0.0, 0.0, -1.0]), rcfg.light_dir_jitter, 3)
    light_dir /= np.linalg.norm(light_dir)
    ambient = max(0.0, float(jitter(scene.HEADLIGHT_AMBIENT, rcfg.ambient_jitter)))
    diffuse = max(0.0, float(jitter(scene.LIGHT_DIFFUSE, rcfg.light_diffuse_jitter)))
    ambient, diffuse = _brightness_band(ambient, diffuse)
    rope = np.clip(jitter(np.array(scene.ROPE_RGBA[:3]), rcfg.rope_rgb_jitter, 3),
                   ROPE_MIN_CHANNEL, 1.0)
    table = np.clip(jitter(np.array(scene.TABLE_RGBA[:3]), rcfg.table_rgb_jitter, 3), 0.0, 1.0)
    table *= min(1.0, TABLE_MAX_CHANNEL / max(float(table.max()), 1e-9))
    texture = int(rng.integers(0, scene.N_TABLE_TEXTURES)) if rcfg.table_texture else -1
    params = {
        "light_dir": light_dir.tolist(),
        "light_pos": jitter(np.array([0.0, 0.0, 1.0]), rcfg.light_pos_jitter_m, 3).tolist(),
        "ambient": ambient,
        "diffuse": diffuse,
        "specular": max(0.0, float(jitter(scene.LIGHT_SPECULAR, rcfg.specular_jitter))),
        "rope_rgb": rope.tolist(),
        "table_rgb": table.tolist(),
        "table_texture": texture,
        "texrepeat": rng.uniform(*_TEXREPEAT_RANGE, size=2).tolist(),
        "camera_offset_m": jitter(np.zeros(3), rcfg.camera_pos_jitter_m, 3).tolist(),
        "friction_delta": jitter(np.zeros(3), np.array(rcfg.friction_jitter), 3).tolist(),
        "damping_extra": float(rng.uniform(0.0, rcfg.damping_extra_max)),
        "mass_delta_kg": jitter(np.zeros(n), rcfg.mass_jitter_kg, n).tolist(),
        "inertia_delta": jitter(np.zeros((n, 3)), rcfg.inertia_jitter, (n, 3)).tolist(),
    }
    return params


def _brightness_band(ambient: float, diffuse: float) -> tuple[float, float]:
    """Scale (ambient, diffuse) together into the band that keeps the rope mask valid."""
    rope_level = ambient + ROPE_EDGE_COS * diffuse
    if rope_level < ROPE_LIGHT_MIN:
        scale = ROPE_LIGHT_MIN / max(rope_level, 1e-9)
        ambient, diffuse = ambient * scale, diffuse * scale
    if ambient + diffuse > TABLE_LIGHT_MAX:
        scale = TABLE_LIGHT_MAX / (ambient + diffuse)
        ambient, diffuse = ambient * scale, diffuse * scale
    return ambient, diffuse


def _restore(model: mujoco.MjModel, base: mujoco.MjModel) -> None:
    """Copy every field that `apply_dr` touches back from the base model."""
    model.vis.headlight.ambient[:] = base.vis.headlight.ambient
    for name in ("light_dir", "light_pos", "light_diffuse", "light_specular", "mat_rgba",
                 "mat_texrepeat", "geom_matid", "geom_rgba", "cam_pos", "geom_friction",
                 "dof_damping", "body_mass", "body_inertia"):
        getattr(model, name)[:] = getattr(base, name)


def apply_dr(model: mujoco.MjModel, base_model: mujoco.MjModel, params: dict | None) -> None:
    """Restore `model` from `base_model`, then apply `params` (None: restore only).

    The caller runs `mj_forward` afterwards (light directions and camera positions in
    `MjData` are derived from the model there).
    """
    _restore(model, base_model)
    if params is None:
        return
    light = model.light("top").id
    model.light_dir[light] = params["light_dir"]
    model.light_pos[light] = params["light_pos"]
    model.light_diffuse[light] = [params["diffuse"]] * 3
    model.light_specular[light] = [params["specular"]] * 3
    model.vis.headlight.ambient[:] = [params["ambient"]] * 3

    model.mat_rgba[model.material("rope").id, :3] = params["rope_rgb"]
    table_geom = model.geom("table").id
    if params["table_texture"] >= 0:
        mat = model.material(f"table_tex{params['table_texture']}").id
        model.mat_texrepeat[mat] = params["texrepeat"]
    else:
        mat = model.material("table_plain").id
    model.geom_matid[table_geom] = mat
    model.mat_rgba[mat, :3] = params["table_rgb"]
    model.cam_pos[model.camera("top").id] += np.asarray(params["camera_offset_m"])

    rope_geoms = [model.geom(f"G{i}").id for i in range(len(params["mass_delta_kg"]))]
    contact_geoms = rope_geoms + [table_geom]
    model.geom_friction[contact_geoms] = np.maximum(
        0.0, base_model.geom_friction[contact_geoms] + np.asarray(params["friction_delta"]))
    hinges = model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE
    model.dof_damping[model.jnt_dofadr[hinges]] += params["damping_extra"]
    bodies = [model.body(f"B{i}").id for i in range(len(rope_geoms))]
    model.body_mass[bodies] = np.maximum(
        base_model.body_mass[bodies] + np.asarray(params["mass_delta_kg"]), _MIN_MASS_KG)
    model.body_inertia[bodies] = np.maximum(
        base_model.body_inertia[bodies] + np.asarray(params["inertia_delta"]), _MIN_INERTIA)
