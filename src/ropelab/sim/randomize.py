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

The `hard` level (RandomizationConfig.level; docs/evaluation.md, "Hard visuals") draws
today's DR first, from the same generator (so its physics and camera are DR's), then
overrides the visuals on purpose outside those bands, so that CFM's threshold mask fails:
rope and table colours anywhere in RGB (a rope may be darker than its table) as long as a
person still tells them apart (MIN_ROPE_TABLE_DELTA_E), always a texture, light tilted
up to HARD_LIGHT_TILT_DEG with shadows on, ambient and diffuse light over HARD_AMBIENT and
HARD_DIFFUSE, and 0 to MAX_DISTRACTORS static objects in colours near the rope's
(scene.py: contact-free, never rope geoms, so never picked). Its picks come from the
simulator's segmentation of the rope (RopeWorld.pick_mask), not from the image.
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

# ---- the hard level ------------------------------------------------------------------------
# The least contrast between a hard rope and its table: CIE76 colour difference (Delta E in
# CIELAB, the colours read as sRGB) between the rope colour and each tone of the table
# (the plain colour and the textures' darker tones, TABLE_TONES). A just-noticeable
# difference is about 2.3 and 10 reads as "another colour"; a rope one to two pixels wide on a
# textured 64x64 table needs more to stand out at a glance, so 25: e.g. a mid-grey rope on
# a white table passes, a rope one shade off its table is re-drawn.
MIN_ROPE_TABLE_DELTA_E = 25.0
TABLE_TONES = (1.0, 0.7, 0.6)  # texture rgb1, rgb2 and mark tones (scene._add_materials)
HARD_LIGHT_TILT_DEG = 40.0  # light direction up to this far from straight down (DR: ~8)
HARD_AMBIENT = (0.15, 0.9)  # headlight ambient U(lo, hi), no band (DR: 0.7 +- 0.5, banded)
HARD_DIFFUSE = (0.2, 1.0)  # top light diffuse U(lo, hi)
HARD_SPECULAR = (0.0, 0.6)  # top light specular U(lo, hi)
DISTRACTOR_RGB_JITTER = 0.12  # +- per channel around the rope colour: rope-like objects
DISTRACTOR_EDGE_M = 0.04  # distractor centres stay this far inside the walls
_MAX_COLOUR_DRAWS = 1000  # re-draws of (rope, table) before giving up (a bug, not a draw)
# Distractor shapes: size ranges (lo, hi) per MuJoCo size entry, metres. Low enough (tops
# below 8 mm, the rope's axis height) that the rope passing over one stays on top in view.
DISTRACTOR_KINDS = ("capsule", "box", "cylinder")
_DISTRACTOR_SIZES = {  # a loose rope piece, a flat block, a flat disc
    "capsule": ((0.004, 0.006), (0.02, 0.06), (0.0, 0.0)),  # radius, half-length
    "box": ((0.01, 0.04), (0.01, 0.04), (0.002, 0.004)),  # half x, y, z
    "cylinder": ((0.01, 0.03), (0.002, 0.004), (0.0, 0.0)),  # radius, half-height
}
_GEOM_TYPES = {"capsule": mujoco.mjtGeom.mjGEOM_CAPSULE, "box": mujoco.mjtGeom.mjGEOM_BOX,
               "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER}


def draw_dr(rcfg: RandomizationConfig, rng: np.random.Generator,
            n_links: int = SimConfig().n_links,
            table_half_m: float = SimConfig().table_half_m) -> dict:
    """One trajectory's randomization parameters (JSON-able) at `rcfg.level`, from `rng`
    only: `dr` (and `none`, for a caller that asks anyway) is today's DR (`_draw_dr`),
    `hard` is that draw with the hard visuals drawn after it (`draw_hard`)."""
    params = _draw_dr(rcfg, rng, n_links)
    return draw_hard(params, rng, table_half_m) if rcfg.level == "hard" else params


def _draw_dr(rcfg: RandomizationConfig, rng: np.random.Generator, n_links: int) -> dict:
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


def draw_hard(dr_params: dict, rng: np.random.Generator,
              table_half_m: float = SimConfig().table_half_m) -> dict:
    """`dr_params` with the hard visuals (module docstring) drawn from `rng` over them."""
    for _ in range(_MAX_COLOUR_DRAWS):
        rope, table = rng.uniform(0.0, 1.0, 3), rng.uniform(0.0, 1.0, 3)
        if rope_table_delta_e(rope, table) >= MIN_ROPE_TABLE_DELTA_E:
            break
    else:
        raise RuntimeError(f"no rope/table colours {MIN_ROPE_TABLE_DELTA_E} apart in "
                           f"{_MAX_COLOUR_DRAWS} draws")
    tilt = np.radians(rng.uniform(0.0, HARD_LIGHT_TILT_DEG))
    azimuth = rng.uniform(0.0, 2 * np.pi)
    light_dir = [np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), -np.cos(tilt)]
    half = table_half_m - DISTRACTOR_EDGE_M
    distractors = []
    for _ in range(int(rng.integers(0, scene.MAX_DISTRACTORS + 1))):
        kind = DISTRACTOR_KINDS[int(rng.integers(0, len(DISTRACTOR_KINDS)))]
        distractors.append({
            "kind": kind, "xy": rng.uniform(-half, half, 2).tolist(),
            "yaw": float(rng.uniform(0.0, np.pi)),
            "size": rng.uniform(*np.array(_DISTRACTOR_SIZES[kind]).T).tolist(),
            "rgb": np.clip(rope + rng.uniform(-1, 1, 3) * DISTRACTOR_RGB_JITTER, 0, 1).tolist()})
    return {**dr_params, "level": "hard", "rope_rgb": rope.tolist(), "table_rgb": table.tolist(),
            "table_texture": int(rng.integers(0, scene.N_TABLE_TEXTURES)),
            "light_dir": light_dir, "ambient": float(rng.uniform(*HARD_AMBIENT)),
            "diffuse": float(rng.uniform(*HARD_DIFFUSE)),
            "specular": float(rng.uniform(*HARD_SPECULAR)), "shadows": True,
            "distractors": distractors}


def _srgb_to_lab(rgb: np.ndarray) -> np.ndarray:
    """CIELAB (D65) of sRGB colours (..., 3) in [0, 1]."""
    rgb = np.asarray(rgb, dtype=np.float64)
    linear = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    xyz = linear @ np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722],
                             [0.0193, 0.1192, 0.9505]]).T / np.array([0.9505, 1.0, 1.089])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]),
                     200 * (f[..., 1] - f[..., 2])], axis=-1)


def rope_table_delta_e(rope_rgb: np.ndarray, table_rgb: np.ndarray) -> float:
    """The least CIE76 Delta E between the rope colour and the table's tones (TABLE_TONES)."""
    tones = np.asarray(TABLE_TONES)[:, None] * np.asarray(table_rgb)[None, :]
    return float(np.linalg.norm(_srgb_to_lab(tones) - _srgb_to_lab(rope_rgb), axis=-1).min())


def _apply_distractors(model: mujoco.MjModel, distractors: list[dict]) -> None:
    """Show, place and colour the first len(distractors) geoms D0.. (scene.py)."""
    for k, d in enumerate(distractors):
        g = model.geom(f"D{k}").id
        size = np.asarray(d["size"], dtype=np.float64)
        # centre heights: a capsule lies sunk to a quarter of its radius, a block or a disc
        # stands on the table
        height = {"capsule": size[0] / 4, "box": size[2], "cylinder": size[1]}[d["kind"]]
        model.geom_type[g] = _GEOM_TYPES[d["kind"]]
        model.geom_size[g] = size
        model.geom_pos[g] = [d["xy"][0], d["xy"][1], height]
        yaw = float(d["yaw"])
        quat = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])  # about the table normal
        if d["kind"] == "capsule":  # its axis (local z) laid along the table first
            lie = np.array([np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0])
            mujoco.mju_mulQuat(quat, quat.copy(), lie)
        model.geom_quat[g] = quat
        model.geom_rgba[g] = [*d["rgb"], 1.0]
        model.geom_group[g] = scene.DISTRACTOR_SHOWN_GROUP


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
                 "dof_damping", "body_mass", "body_inertia", "light_castshadow", "geom_type",
                 "geom_size", "geom_pos", "geom_quat", "geom_group"):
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
    if params.get("level") == "hard":
        model.light_castshadow[light] = params["shadows"]
        _apply_distractors(model, params["distractors"])


def casts_shadows(params: dict | None) -> bool:
    """Whether the images under `params` need the renderer's shadow pass (hard only)."""
    return bool(params and params.get("shadows"))


def segmented_picks(params: dict | None) -> bool:
    """Whether picks under `params` come from the rope's segmentation (hard) instead of the
    threshold mask of the image (none, dr: CFM's rule still holds there)."""
    return bool(params and params.get("level") == "hard")
