"""Representation diagnostics that need no planner: does the latent know where the rope is?

`ropelab diagnose --run RUN --data DATA --out DIR` measures, on the held-out split (the val
split where the data set has one, else test: `data.splits.held_out_split`; below "test frames")
and on train frames for fitting the probe, three things a good planning latent should have
(docs/evaluation.md, "Representation diagnostics"):

(a) Rank agreement of the planner's cost with the truth: the Spearman correlation between
    `model.distance(encode(x), encode(y))` and `geom_error(links(x), links(y))` over random
    pairs of test frames, and over near pairs (true geom error below `NEAR_M`), where a
    one-step planner makes its choices.
(b) A linear probe: ridge regression from the latent to the 25x2 link positions, fitted on
    train frames; its pooled R² on test frames says how linearly decodable the shape is.
(c) The one-step prediction: the same probe's R² for the links of o_{t+1} read from
    `predict(encode(o_t), a_t)`, beside its R² from `encode(o_{t+1})` (the reference), and
    the Spearman correlation of `distance(predicted, encode(x))` with the geom error between
    o_{t+1} and random test frames x: the very ranking the planner relies on. And the
    prediction's own error, `distance(predicted, encode(o_{t+1}))`, beside that of
    predicting "nothing moves" (`encode(o_t)`) and of the prediction put on the encoder's
    set (`model.project`, what `plan.project_predictions` scores): a model whose prediction
    is further from the truth than "nothing moves" misleads the planner.
(d) Toward the goals. The Spearman correlation of the latent distance with the geom error
    from each named goal to the test frames (the ranking the planner needs toward that goal),
    and the angle sweep, which asks whether the latent knows which way a straight rope points:
    straight ropes through the table centre every SWEEP_STEP_DEG (the named goals are four of
    them), rendered without DR. Per named goal, the Spearman correlation of the latent distance
    with the geom error along the sweep, and where the rope perpendicular to the goal ranks
    among the test frames: the fraction of test frames whose distance to the goal is smaller,
    for the latent and for the truth; and the distance to the ropes one step (15°) off the
    goal over that to the perpendicular one, which says how steep the bottom of the
    landscape is, where a planner near the goal chooses. A latent that puts "straight, the
    wrong way" nearer the goal than most test frames, where the geom error does not, rewards
    straightening over turning: a one-step planner then lays the rope straight and stops.

Latents that are not flat vectors (visual_forward's image latent, PlaNet's concat of belief,
state and frame embedding) enter the probe flattened, exactly as `encode` / `predict` return
them; the distances are always the method's own `distance`. The model runs in fp32 under
inference mode (the planner may autocast to bf16). Spearman and ridge are numpy only (no scipy).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from ropelab.config import Config, SimConfig
from ropelab.data.readers import SplitArrays, open_dataset
from ropelab.data.sim_version import check_dataset_simulator
from ropelab.data.splits import held_out_split
from ropelab.eval.encoding import encode_frames, pair_distances, predict_latents
from ropelab.eval.measures import MIN_PROBE_FRAMES, DiagnoseOptions
from ropelab.eval.ranking import image_cost_scores, rank_model, ranking_set, state_count
from ropelab.eval.stats import spearman
from ropelab.models.base import WorldModel
from ropelab.task import geom_errors
from ropelab.utils.errors import UserError
from ropelab.utils.log import get_logger
from ropelab.utils.seeding import make_rng

log = get_logger(__name__)

FORMAT = "ropelab-diagnostics-v1"
NEAR_M = 1.0  # "near" pairs: true geom error below this (metres; diagnostics.json records the
# random pairs' median, ~4 m on the tiny test data set)
NEAR_POOL = 20  # candidate pairs drawn per wanted near pair
SWEEP_STEP_DEG = 15  # the angle sweep's straight ropes: 0, 15, ..., 165 degrees
RIDGE_ALPHAS = (1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0)  # per-sample ridge penalties tried
VALIDATION_FRACTION = 0.2  # of the probe's train frames, held out to choose alpha
# make_rng(seed, key) streams, one per random choice, so changing one cap moves no other draw
TRAIN_FRAMES, TEST_FRAMES, PAIRS, NEAR_PAIRS, ONE_STEP_PAIRS, ALPHA_SPLIT = range(6)


def r2_pooled(y_true: np.ndarray, y_pred: np.ndarray) -> float:
    """1 - SSE / SST over all outputs together, SST about each output's own mean."""
    y_true, y_pred = np.asarray(y_true, np.float64), np.asarray(y_pred, np.float64)
    sst = float(((y_true - y_true.mean(0)) ** 2).sum())
    return 1.0 - float(((y_true - y_pred) ** 2).sum()) / sst if sst > 0 else math.nan


@dataclass
class RidgeProbe:
    """A fitted linear map x -> y: standardised inputs, centred outputs, ridge weights."""

    x_mean: np.ndarray
    x_scale: np.ndarray
    y_mean: np.ndarray
    weights: np.ndarray  # (D, K)
    alpha: float

    def predict(self, x: np.ndarray) -> np.ndarray:
        """(N, D) -> (N, K)."""
        return ((np.asarray(x, np.float64) - self.x_mean) / self.x_scale) @ self.weights \
            + self.y_mean


def fit_ridge(x: np.ndarray, y: np.ndarray, alphas: tuple[float, ...]) -> list[RidgeProbe]:
    """Closed-form ridge, min |Xw - y|² / N + alpha |w|² on standardised inputs, one probe
    per alpha (the Gram matrix is formed once for all of them).

    Solved in the smaller of the two equivalent forms: (XᵀX + αN I)⁻¹ Xᵀy when D <= N,
    Xᵀ(XXᵀ + αN I)⁻¹ y otherwise (an image latent has D = 12,288 and N ~ 2,000).
    Constant input columns are left unscaled (they standardise to 0 and get weight 0).
    """
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    x_mean, y_mean = x.mean(0), y.mean(0)
    x_scale = x.std(0)
    x_scale[x_scale == 0] = 1.0
    xs, yc = (x - x_mean) / x_scale, y - y_mean
    n, d = xs.shape
    if d <= n:
        gram, rhs = xs.T @ xs, xs.T @ yc
        weights = [np.linalg.solve(gram + alpha * n * np.eye(d), rhs) for alpha in alphas]
    else:
        gram = xs @ xs.T
        weights = [xs.T @ np.linalg.solve(gram + alpha * n * np.eye(n), yc) for alpha in alphas]
    return [RidgeProbe(x_mean, x_scale, y_mean, w, alpha) for w, alpha in zip(weights, alphas)]


def fit_probe(x: np.ndarray, y: np.ndarray, rng: np.random.Generator,
              alphas: tuple[float, ...] = RIDGE_ALPHAS) -> tuple[RidgeProbe, dict[str, float]]:
    """Ridge with alpha chosen by R² on a random VALIDATION_FRACTION of the rows, then refitted
    on all rows; returns the probe and the validation R² of every alpha tried."""
    n = len(x)
    if n < MIN_PROBE_FRAMES:
        raise UserError(f"the linear probe needs at least {MIN_PROBE_FRAMES} train frames, "
                        f"got {n}")
    perm = rng.permutation(n)
    n_val = max(1, round(n * VALIDATION_FRACTION))
    val, fit = perm[:n_val], perm[n_val:]
    scores = {repr(p.alpha): r2_pooled(y[val], p.predict(x[val]))
              for p in fit_ridge(x[fit], y[fit], alphas)}
    finite = {a: s for a, s in scores.items() if math.isfinite(s)}
    best = float(max(finite, key=finite.get)) if finite else alphas[-1]
    return fit_ridge(x, y, (best,))[0], scores


# ---- the model on data set frames ---------------------------------------------------------
def sample_frames(arrays: SplitArrays, cap: int, rng: np.random.Generator,
                  steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Up to `cap` distinct (trajectory, step) pairs, step < `steps`, in file order."""
    total = arrays.n_trajectories * steps
    flat = np.sort(rng.choice(total, size=min(cap, total), replace=False))
    return flat // steps, flat % steps


def sample_trajectories(arrays: SplitArrays, cap_frames: int,
                        rng: np.random.Generator) -> np.ndarray:
    """Sorted distinct trajectories holding at most `cap_frames` frames (at least one)."""
    count = min(arrays.n_trajectories, max(1, cap_frames // (arrays.length + 1)))
    return np.sort(rng.choice(arrays.n_trajectories, size=count, replace=False))


def random_pairs(n: int, m: int, count: int,
                 rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Up to `count` distinct pairs (i < n, j < m), uniformly without replacement; with
    m == n the pairs (i, i) are left out (a frame and itself)."""
    same = n == m
    total = n * (m - 1) if same else n * m
    k = rng.choice(total, size=min(count, total), replace=False)
    i, j = np.divmod(k, m - 1 if same else m)
    return i, j + (j >= i) if same else j


def _flat(latents: Tensor) -> np.ndarray:
    return latents.reshape(len(latents), -1).double().cpu().numpy()


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _ratio(a: float, b: float) -> float | None:
    return float(a / b) if b > 0 else None


def study_options(cfg: Config) -> DiagnoseOptions:
    """The options a study diagnoses its runs with: the defaults, but the action-ranking
    check's sizes from `cfg.study` (a toy profile shrinks them)."""
    return DiagnoseOptions(ranking_states=cfg.study.ranking_states,
                           ranking_candidates=cfg.study.ranking_candidates)


# ---- the verb -----------------------------------------------------------------------------
def diagnose(run: Path, data: Path, out: Path, options: DiagnoseOptions | None = None,
             allow_sim_mismatch: bool = False, cache_dir: Path | None = None) -> Path:
    """Write diagnostics.json, diagnostics.md and scatter.png for `run` on `data` into `out`.

    UserError (before any file is written) for a run without a checkpoint, a path that is not
    a data set, a data set without a non-empty test split, or caps below 2. The ranking
    check draws at most the test split's intermediate frames (`ranking.state_count`).
    """
    from ropelab.train.checkpoint import load_model, resolve
    from ropelab.train.rundir import check_run_simulator
    from ropelab.utils.device import resolve_device

    options = options or DiagnoseOptions()
    options.check()
    run, data, out = Path(run), Path(data), Path(out)
    checkpoint = resolve(run)
    dataset = open_dataset(data)
    check_dataset_simulator(data, allow_sim_mismatch)
    check_run_simulator(run, allow_sim_mismatch)
    held = held_out_split(dataset.manifest)  # val where there is one: no evaluation start
    splits = {name: dataset.split(name) for name in ("train", held)}
    for name, arrays in splits.items():
        if arrays.n_trajectories == 0:
            raise UserError(f"{data}: split {name!r} is empty; diagnose needs train frames "
                            "for the probe and test frames to measure")
    device = resolve_device(options.device)
    model = load_model(run, "best", device)
    result = measure(model, splits["train"], splits[held], options, device, dataset.sim)
    if held != "test":  # a diagnostics.json of a data set without val reads as it always did
        result["frames"]["split"] = held
    states = state_count(options.ranking_states, splits[held].n_trajectories,
                         splits[held].length)
    rs = ranking_set(dataset, states, options.ranking_candidates, options.seed,
                     cache_dir if cache_dir is not None else out)
    result["action_ranking"] = {**rank_model(model, rs, device),
                                "image_costs": image_cost_scores(rs),
                                "states": states,
                                "candidates": options.ranking_candidates}
    result = {"format": FORMAT, "run": str(run.resolve()), "checkpoint": checkpoint.stem,
              "method": model.cfg.method, "data": str(data.resolve()), "device": str(device),
              "options": asdict(options), **result}
    _write(out, result)
    return out


def measure(model: WorldModel, train: SplitArrays, test: SplitArrays, options: DiagnoseOptions,
            device: torch.device, sim: SimConfig) -> dict[str, Any]:
    """The four diagnostics as a JSON-able dict (plus "scatter": the random pairs' points,
    for the figure; the angle sweep keeps its curves for `sweep_figure`)."""
    seed = options.seed
    tr, tt = sample_frames(train, options.probe_frames, make_rng(seed, TRAIN_FRAMES),
                           train.length + 1)
    # Whole test trajectories, so that every test transition's two frames are encoded once.
    steps = test.length + 1
    trajectories = sample_trajectories(test, options.test_frames, make_rng(seed, TEST_FRAMES))
    te, ts = np.repeat(trajectories, steps), np.tile(np.arange(steps), len(trajectories))
    z_train = encode_frames(model, train.obs(tr, tt), device, "encode train")
    z_test = encode_frames(model, test.obs(te, ts), device, "encode test")
    links_train = train.links(tr, tt).astype(np.float64)
    links_test = test.links(te, ts).astype(np.float64)

    # (a) the planner's cost against the true geom error
    i, j = random_pairs(len(te), len(te), options.pairs, make_rng(seed, PAIRS))
    dist = pair_distances(model, z_test[i], z_test[j])
    geom = geom_errors(links_test[i], links_test[j])
    ci, cj = random_pairs(len(te), len(te), options.pairs * NEAR_POOL,
                          make_rng(seed, NEAR_PAIRS))
    near = np.flatnonzero(geom_errors(links_test[ci], links_test[cj]) < NEAR_M)[:options.pairs]
    ni, nj = ci[near], cj[near]
    near_geom = geom_errors(links_test[ni], links_test[nj])
    near_dist = pair_distances(model, z_test[ni], z_test[nj])

    # (b) the linear probe
    probe, validation = fit_probe(_flat(z_train), links_train.reshape(len(tr), -1),
                                  make_rng(seed, ALPHA_SPLIT))
    r2_test = r2_pooled(links_test.reshape(len(te), -1), probe.predict(_flat(z_test)))
    r2_train = r2_pooled(links_train.reshape(len(tr), -1), probe.predict(_flat(z_train)))

    # (c) the one-step prediction, on every transition of those test trajectories
    now = np.flatnonzero(ts < test.length)  # o_t is frame `now`, o_{t+1} frame `now + 1`
    z_pred = predict_latents(model, z_test[now], test.actions(te[now], ts[now]), device)
    links_next = links_test[now + 1].reshape(len(now), -1)
    r2_pred = r2_pooled(links_next, probe.predict(_flat(z_pred)))
    r2_next = r2_pooled(links_next, probe.predict(_flat(z_test[now + 1])))
    z_next = z_test[now + 1]
    with torch.inference_mode():
        z_proj = model.project(z_pred)
    errors = {"predicted": pair_distances(model, z_pred, z_next),
              "projected": pair_distances(model, z_proj, z_next),
              "no_move": pair_distances(model, z_test[now], z_next)}
    p, x = random_pairs(len(now), len(te), options.pairs, make_rng(seed, ONE_STEP_PAIRS))
    step_dist = pair_distances(model, z_pred[p], z_test[x])
    step_geom = geom_errors(links_test[now + 1][p], links_test[x])

    return {
        "latent_shape": list(z_test.shape[1:]),
        "latent_dim": int(np.prod(z_test.shape[1:])),
        "frames": {"probe_train": len(tr), "test": len(te), "test_trajectories":
                   len(trajectories), "test_transitions": len(now)},
        "distance_vs_geom_error": {
            "random": {"spearman": _finite(spearman(dist, geom)), "n": len(i),
                       "geom_error_median_m": float(np.median(geom))},
            "near": {"spearman": _finite(spearman(near_dist, near_geom)), "n": len(near),
                     "threshold_m": NEAR_M, "candidates": len(ci)},
        },
        "probe": {"r2_test": _finite(r2_test), "r2_train": _finite(r2_train),
                  "alpha": probe.alpha, "validation_r2": {a: _finite(s)
                                                          for a, s in validation.items()},
                  "n_train": len(tr), "n_test": len(te), "outputs": links_train[0].size},
        "one_step": {"probe_r2_predicted": _finite(r2_pred),
                     "probe_r2_encoded_next": _finite(r2_next), "n_transitions": len(now),
                     "spearman": _finite(spearman(step_dist, step_geom)), "n_pairs": len(p),
                     "error": {k: _finite(float(v.mean())) for k, v in errors.items()}},
        "angle_sweep": angle_sweep(model, sim, z_test, links_test, device),
        "scatter": {"geom_error_m": geom.tolist(), "latent_distance": dist.tolist()},
    }


def angle_sweep(model: WorldModel, sim: SimConfig, z_test: Tensor, links_test: np.ndarray,
                device: torch.device) -> dict[str, Any]:
    """(d): per named goal, the latent distance and the geom error to the straight ropes of
    the sweep, their Spearman correlation along it and over the test frames (the planner's
    ranking toward that goal), and the rank of the perpendicular rope among the test frames
    (latent and truth); "mean" averages the goals."""
    from ropelab.sim.goals import straight_ropes
    from ropelab.task import straight_goal_angles

    angles = list(range(0, 180, SWEEP_STEP_DEG))
    ropes = straight_ropes([float(a) for a in angles], sim)
    z_rope = encode_frames(model, np.stack([image for _, image, _ in ropes]), device)
    links_rope = np.stack([links for links, _, _ in ropes])
    goals = {}
    for name, theta in straight_goal_angles().items():
        k = angles.index(int(theta))  # the named goal is the sweep's rope at its angle
        perp = angles.index(int(theta + 90) % 180)
        latent = pair_distances(model, z_rope[k:k + 1].expand_as(z_rope), z_rope)
        geom = geom_errors(np.broadcast_to(links_rope[k], links_rope.shape), links_rope)
        latent_test = pair_distances(model, z_rope[k:k + 1].expand_as(z_test), z_test)
        geom_test = geom_errors(np.broadcast_to(links_rope[k], links_test.shape), links_test)
        near = [(k - 1) % len(angles), (k + 1) % len(angles)]  # one step either side
        goals[name] = {"spearman": _finite(spearman(latent, geom)),
                       "test_frames_spearman": _finite(spearman(latent_test, geom_test)),
                       "perpendicular_rank_latent": float(np.mean(latent_test < latent[perp])),
                       "perpendicular_rank_true": float(np.mean(geom_test < geom[perp])),
                       "step_over_perpendicular_latent": _ratio(latent[near].mean(),
                                                                latent[perp]),
                       "step_over_perpendicular_true": _ratio(geom[near].mean(), geom[perp]),
                       "latent_distance": latent.tolist(), "geom_error_m": geom.tolist()}
    keys = ("spearman", "test_frames_spearman", "perpendicular_rank_latent",
            "perpendicular_rank_true",
            "step_over_perpendicular_latent", "step_over_perpendicular_true")
    mean = {key: _finite(float(np.mean([g[key] for g in goals.values()
                                        if g[key] is not None] or [math.nan])))
            for key in keys}
    return {"angles_deg": angles, "step_deg": SWEEP_STEP_DEG, "n_test": len(z_test),
            "goals": goals, "mean": mean}


def _fmt(value: float | str | None) -> str:
    if isinstance(value, str):
        return value
    if value is None:
        return "—"
    return f"{value:.3f}" if abs(value) < 1000 else f"{value:.3g}"


def markdown(result: dict[str, Any]) -> str:
    """The one small table of diagnostics.md."""
    a, b, c, d = (result[k] for k in ("distance_vs_geom_error", "probe", "one_step",
                                      "angle_sweep"))
    rows = [
        ("Spearman(latent distance, geom error), random test pairs", a["random"]["spearman"],
         a["random"]["n"]),
        (f"Spearman, near pairs (geom error < {a['near']['threshold_m']:g} m)",
         a["near"]["spearman"], a["near"]["n"]),
        ("linear probe R² (links from latent), test frames", b["r2_test"], b["n_test"]),
        ("one-step: probe R² of next links from predicted latent", c["probe_r2_predicted"],
         c["n_transitions"]),
        ("one-step: probe R² from the encoded next frame (reference)",
         c["probe_r2_encoded_next"], c["n_transitions"]),
        ("one-step: Spearman(distance(predicted, x), geom error(next, x))", c["spearman"],
         c["n_pairs"]),
        ("one-step error: mean distance(predicted, encoded next)", c["error"]["predicted"],
         c["n_transitions"]),
        ("one-step error of the prediction put on the encoder's set (model.project)",
         c["error"]["projected"], c["n_transitions"]),
        ("one-step error of 'nothing moves' (the current latent)", c["error"]["no_move"],
         c["n_transitions"]),
        ("goal-centred: Spearman(latent distance, geom error) from each named goal to the "
         "test frames, mean of the goals", d["mean"]["test_frames_spearman"], d["n_test"]),
        (f"angle sweep: Spearman(latent distance, geom error) along straight ropes every "
         f"{d['step_deg']}°, mean of the named goals", d["mean"]["spearman"],
         len(d["angles_deg"])),
        ("angle sweep: test frames nearer the goal than the perpendicular straight rope, "
         "in latent distance", d["mean"]["perpendicular_rank_latent"], d["n_test"]),
        ("angle sweep: the same in geom error (the truth)", d["mean"]["perpendicular_rank_true"],
         d["n_test"]),
        (f"angle sweep: distance to the ropes {d['step_deg']}° off the goal / to the "
         "perpendicular one, in latent distance", d["mean"]["step_over_perpendicular_latent"],
         len(d["goals"])),
        ("angle sweep: the same in geom error (the truth)",
         d["mean"]["step_over_perpendicular_true"], len(d["goals"])),
    ]
    r = result["action_ranking"]
    for label, key in (("its own prediction", "model"), ("true next frames", "true_dynamics"),
                       ("anchored cost, its own prediction", "model_anchored"),
                       ("goal critic's score", "model_critic")):
        if key not in r:  # only a model whose cost can be anchored, or that has a critic
            continue
        rows += [(f"action ranking ({label}): Spearman(score, true error) per state",
                  r[key]["rho"], r["states"]),
                 (f"action ranking ({label}): top-1 regret / candidates' std", r[key]["regret"],
                  r["states"])]
    rows += [(f"action ranking, image cost {name} (true next frames): ρ / regret",
              f"{_fmt(c['rho'])} / {_fmt(c['regret'])}", r["states"])
             for name, c in r["image_costs"].items()]
    lines = [f"# Representation diagnostics: {result['method']}", "",
             f"Run `{result['run']}` ({result['checkpoint']}.pt), data `{result['data']}`, "
             f"seed {result['options']['seed']}; latent {result['latent_dim']}-d "
             f"{tuple(result['latent_shape'])}, probe alpha {b['alpha']:g}.", "",
             "| quantity | value | n |", "|---|---:|---:|"]
    lines += [f"| {name} | {_fmt(value)} | {n} |" for name, value, n in rows]
    return "\n".join(lines) + "\n"


def sweep_figure(result: dict[str, Any]) -> Any:
    """(d) as curves: per named goal, the latent distance to the straight rope at each angle
    (solid) and the geom error (dashed), each divided by its maximum along the sweep."""
    from matplotlib.figure import Figure

    sweep = result["angle_sweep"]
    fig = Figure(figsize=(4.5, 3.4))
    ax = fig.add_subplot()
    for i, (name, g) in enumerate(sweep["goals"].items()):
        color = f"C{i}"
        for key, style in (("latent_distance", "-"), ("geom_error_m", "--")):
            y = np.asarray(g[key])
            ax.plot(sweep["angles_deg"], y / max(float(y.max()), 1e-12), style, color=color,
                    label=f"goal {name}°" if key == "latent_distance" else None)
    ax.set_xlabel("angle of the straight rope (°)")
    ax.set_ylabel("distance to the goal / its max")
    ax.set_title(f"{result['method']}: latent distance (solid), geom error (dashed)",
                 fontsize=8)
    ax.legend(fontsize=7)
    return fig


def _write(out: Path, result: dict[str, Any]) -> None:
    from matplotlib.figure import Figure

    from ropelab.sim.draw import save_figure
    from ropelab.utils.io import atomic_write, write_json

    scatter = result.pop("scatter")
    fig = Figure(figsize=(4.5, 3.4))
    ax = fig.add_subplot()
    ax.scatter(scatter["geom_error_m"], scatter["latent_distance"], s=4, alpha=0.5)
    ax.axvline(NEAR_M, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("true geom error (m)")
    ax.set_ylabel("latent distance")
    rho = result["distance_vs_geom_error"]["random"]
    ax.set_title(f"{result['method']}: random test pairs (Spearman {_fmt(rho['spearman'])}, "
                 f"n={rho['n']})", fontsize=8)
    save_figure(fig, out / "scatter.png")
    save_figure(sweep_figure(result), out / "angle_sweep.png")
    write_json(out / "diagnostics.json", result)
    with atomic_write(out / "diagnostics.md", "w") as f:
        f.write(markdown(result))
    log.info("diagnostics of %s: %s", result["method"], out / "diagnostics.md")
