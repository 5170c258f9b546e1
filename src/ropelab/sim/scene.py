"""The rope scene as a `mujoco.MjSpec`: table, walls, 25 capsule links, light, top camera.

Geometry and physics follow CFM's rope_dr.xml (docs/paper.md, appendix), re-derived from
`SimConfig`; every number below comes from the config or is a purely visual constant.
CFM's `composite type="rope"` is not in current MuJoCo, so the chain is built body by body:
link 0 carries a free joint, every later link hangs off its predecessor with two hinges (about
the link's y and z axes: bending in and out of the table plane) at the shared end point.

Rendering speed (collection renders every frame it stores): shadows, reflections and the skybox
are switched off per scene in `render.py`; here the model asks for no multisampling
(`offsamples=0`) and coarse meshes for capsules and the plane (`numslices`/`numstacks`), which
make a 64x64 render much faster with an image that looks the same at that size
(docs/benchmarks.md, "Figures behind code comments").
"""

from __future__ import annotations

from ropelab.sim import backend  # noqa: F401  (first: picks the GL backend before mujoco loads)

import mujoco
import numpy as np

from ropelab.config import SimConfig

# Visual constants (colours are CFM's rope_dr.xml; light levels are ours, chosen so the
# rope's darkest channel renders > rope_rgb_threshold and the table's brightest one below it).
ROPE_RGBA = (1.0, 0.871, 0.678, 1.0)  # CFM rope colour
TABLE_RGBA = (0.18, 0.545, 0.341, 1.0)  # CFM ground colour
# CFM's walls are white, but they lie just outside the nominal view; ours are grey so that a
# DR-jittered camera that catches their inner faces does not put them into the rope mask.
WALL_RGBA = (0.4, 0.4, 0.4, 1.0)
WALL_HEIGHT_M = 0.05  # tall enough that a dragged rope cannot hop over
WALL_THICKNESS_M = 0.02  # walls sit outside the table: inner faces at +-table_half_m
HEADLIGHT_AMBIENT = 0.7  # uniform light from the camera (no direction dependence)
# Directional top light. With ambient + diffuse = 1.05 the flat table's green renders 146 < 150
# and the rope's blue stays > 150 on pixels up to ~36 degrees round the capsule (at 64x64 every
# rope cross-section has a pixel centre within half a pixel, 4.7 mm, of the axis).
LIGHT_DIFFUSE = 0.35
LIGHT_SPECULAR = 0.3  # highlight on the rope only (the table material has no specular)
ROPE_SPECULAR = 0.3  # rope material specular
N_TABLE_TEXTURES = 3  # DR table textures: checker, random dots, gradient (randomize.py)
MESH_SLICES = 8  # coarse capsule/plane meshes: same look at 64x64, far fewer triangles
MESH_STACKS = 4
OFFSCREEN_DEFAULT_PX = 64  # offscreen buffer; render.py resizes it per requested size
# Distractors (the hard visuals, randomize.py): static objects on the table, geoms D0.. of a
# body with no joint added after the rope, so no state, rope geom id or contact changes. They
# have no contacts at all (contype = conaffinity = 0): the rope passes over them, so the
# hard level changes what a planner sees, not the task. Hidden (a geom group MuJoCo's
# default visual options do not draw) until the hard level shows them.
MAX_DISTRACTORS = 3
DISTRACTOR_HIDDEN_GROUP = 5  # mjv_defaultOption draws groups 0-2 only
DISTRACTOR_SHOWN_GROUP = 0


def link_rest_positions(sim: SimConfig) -> np.ndarray:
    """(n_links, 2) x, y of the straight rope along +x, centred on the table (metres)."""
    x = (np.arange(sim.n_links) - (sim.n_links - 1) / 2.0) * sim.link_spacing_m
    return np.stack([x, np.zeros_like(x)], axis=1)


def build_spec(sim: SimConfig) -> mujoco.MjSpec:
    """The scene spec; `build_model` compiles it. Link bodies are named B0..B{n-1}."""
    spec = mujoco.MjSpec()
    spec.modelname = "ropelab_rope"
    spec.option.timestep = sim.timestep_s
    # Sparse Jacobians: +15-20% mj_step/s on the 54-DOF chain with identical results.
    spec.option.jacobian = mujoco.mjtJacobian.mjJAC_SPARSE

    vis = spec.visual
    vis.quality.offsamples = 0
    vis.quality.numslices = MESH_SLICES
    vis.quality.numstacks = MESH_STACKS
    vis.quality.shadowsize = 0
    vis.global_.offwidth = OFFSCREEN_DEFAULT_PX
    vis.global_.offheight = OFFSCREEN_DEFAULT_PX
    vis.headlight.ambient = [HEADLIGHT_AMBIENT] * 3
    vis.headlight.diffuse = [0.0] * 3
    vis.headlight.specular = [0.0] * 3

    _add_materials(spec)
    world = spec.worldbody
    half = sim.table_half_m
    world.add_geom(
        name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[half, half, 0.01],
        material="table_plain", friction=list(sim.friction),
    )
    for i, (sx, sy) in enumerate([(1, 0), (-1, 0), (0, 1), (0, -1)]):
        # A wall's inner face lies on the table edge; long walls overlap at the corners.
        long_half = half + WALL_THICKNESS_M
        size = ([WALL_THICKNESS_M / 2, long_half, WALL_HEIGHT_M / 2] if sx else
                [long_half, WALL_THICKNESS_M / 2, WALL_HEIGHT_M / 2])
        off = half + WALL_THICKNESS_M / 2
        world.add_geom(
            name=f"wall{i}", type=mujoco.mjtGeom.mjGEOM_BOX, size=size,
            pos=[sx * off, sy * off, WALL_HEIGHT_M / 2], material="wall",
        )
    world.add_light(
        name="top", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0, 0, 1.0],
        dir=[0, 0, -1], diffuse=[LIGHT_DIFFUSE] * 3, ambient=[0.0] * 3,
        specular=[LIGHT_SPECULAR] * 3, castshadow=False,
    )
    # Default camera orientation looks down -z with image right = +x, image up = +y.
    world.add_camera(name="top", pos=[0, 0, sim.camera_height_m], fovy=sim.camera_fovy_deg)
    _add_rope(spec, sim)
    _add_distractors(spec)
    return spec


def _add_distractors(spec: mujoco.MjSpec) -> None:
    """MAX_DISTRACTORS hidden, contact-free geoms D0.. on a static body (see above)."""
    body = spec.worldbody.add_body(name="distractors", pos=[0.0, 0.0, 0.0])
    for k in range(MAX_DISTRACTORS):
        body.add_geom(name=f"D{k}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.01, 0.002],
                      pos=[0.0, 0.0, 0.002], contype=0, conaffinity=0,
                      group=DISTRACTOR_HIDDEN_GROUP, rgba=[1.0, 1.0, 1.0, 1.0])


def _add_materials(spec: mujoco.MjSpec) -> None:
    """Rope, wall and table materials; DR switches the table between textured variants."""
    spec.add_material(name="rope", rgba=list(ROPE_RGBA), specular=ROPE_SPECULAR)
    spec.add_material(name="wall", rgba=list(WALL_RGBA), specular=0.0)
    spec.add_material(name="table_plain", rgba=list(TABLE_RGBA), specular=0.0)
    builtins = [
        (mujoco.mjtBuiltin.mjBUILTIN_CHECKER, mujoco.mjtMark.mjMARK_NONE, 0.0),
        (mujoco.mjtBuiltin.mjBUILTIN_FLAT, mujoco.mjtMark.mjMARK_RANDOM, 0.3),
        (mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, mujoco.mjtMark.mjMARK_NONE, 0.0),
    ]
    assert len(builtins) == N_TABLE_TEXTURES
    for k, (builtin, mark, random) in enumerate(builtins):
        # White-to-grey textures: the material's rgba tints them, so DR can recolour the
        # table at run time without re-uploading textures to the GPU.
        spec.add_texture(
            name=f"table_tex{k}", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=builtin,
            mark=mark, random=random, rgb1=[1.0, 1.0, 1.0], rgb2=[0.7, 0.7, 0.7],
            markrgb=[0.6, 0.6, 0.6], width=64, height=64,
        )
        mat = spec.add_material(name=f"table_tex{k}", rgba=list(TABLE_RGBA), specular=0.0)
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"table_tex{k}"
        mat.texrepeat = [4.0, 4.0]


def _add_rope(spec: mujoco.MjSpec, sim: SimConfig) -> None:
    """The capsule chain B0..B{n-1} along +x, resting on the table."""
    rest = link_rest_positions(sim)
    # Capsules' long axis is local z; rotate it onto x (90 degrees about y).
    quat_x = [np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0]
    parent = spec.worldbody
    for i in range(sim.n_links):
        pos = ([rest[0, 0], rest[0, 1], sim.link_radius_m] if i == 0 else
               [sim.link_spacing_m, 0.0, 0.0])
        body = parent.add_body(name=f"B{i}", pos=pos)
        if i == 0:
            body.add_freejoint(name="root")
        else:
            for axis_name, axis in (("y", [0, 1, 0]), ("z", [0, 0, 1])):
                body.add_joint(
                    name=f"J{i}{axis_name}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis,
                    pos=[-sim.link_spacing_m / 2, 0, 0], damping=sim.joint_damping,
                    stiffness=sim.joint_stiffness,
                )
        body.add_geom(
            name=f"G{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, quat=quat_x,
            size=[sim.link_radius_m, sim.link_half_length_m, 0.0], mass=sim.link_mass_kg,
            friction=list(sim.friction), material="rope",
        )
        parent = body


def build_model(sim: SimConfig) -> mujoco.MjModel:
    """Compile the scene."""
    return build_spec(sim).compile()
