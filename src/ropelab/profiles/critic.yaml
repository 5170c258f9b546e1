# The learned goal distance (docs/training.md, "The goal critic"): a critic phi(z_t, a_t) .
# psi(z_g) trained by InfoNCE on frames k steps later in the same trajectory, used as the
# planner's score. Self-supervised: no image cost, no mask, no label anywhere.
# demo's budget (data, training, planning, episodes), on the benchmark's conditions and goal
# sets (study.conditions, study.goal_sets). Rows: ours (encode_once, the latent distance); ours
# with the critic, planned with the critic's score (its heads read detached latents, so its
# latent is ours's: the row differs from ours in the score alone); and `ours change anchored`,
# the threshold planner the critic is measured against. Resumable:
#   ropelab reproduce --profile critic --out study-critic
data:
  trajectories: 500     # 5,000 transitions, whole 10-action windows for encode_once
  length: 10
  test_trajectories: 50
train:
  epochs: 3
  batch_size: 128       # 12 windows of 10 transitions (train.loop.batch_rows)
plan:
  candidates: 20
  actions: 20
eval:
  episodes: 10
  oracle_candidates: 20
  oracle_episodes: 7
models:
  ours:                 # the critic reads whole windows: every ours row encodes each frame once
    encode_once: true
study:
  methods: ["ours"]
  controllers: ["random", "noop", "oracle"]
  dr: false
  conditions: [nodr, hard]
  goal_sets: [named, shapes]
  variants:
    ours critic: ["model.method=ours", "model.encode_once=true",
                  "model.terms={info_nce: {}, critic: {}}", "plan.critic_cost=true"]
    ours change anchored: ["model.method=ours", "model.encode_once=true",
                           "model.terms={info_nce: {}, change: {weight: 1.0, head: 512}}",
                           "plan.anchor_cost=true"]
