# The learned goal distance (docs/training.md, "The goal critic"): a critic phi(z_t, a_t) .
# psi(z_g) trained by InfoNCE on frames k steps later in the same trajectory, used as the
# planner's score. Self-supervised: no image cost, no mask, no label anywhere.
# demo's budget (data, training, planning, episodes), on the benchmark's conditions and goal
# sets (study.conditions, study.goal_sets). One run of ours per condition, with a change head
# and the critic beside it: both read detached latents, so its encoder and dynamics are ours's
# bit for bit (tested) and the three rows differ in the planner's score alone: ours (the latent
# distance), `ours critic` (the critic's score, self-supervised) and `ours change anchored` (the
# threshold planner the critic is measured against). Resumable:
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
  ours:                 # the critic reads whole windows: encode each frame once
    encode_once: true
    terms:
      info_nce: {}
      change: {weight: 1.0, head: 512}
      critic: {}
study:
  methods: ["ours"]
  controllers: ["random", "noop", "oracle"]
  dr: false
  conditions: [nodr, hard]
  goal_sets: [named, shapes]
  variants:             # ours's run, planned with the critic's score or the anchored sw cost
    ours critic: ["model.method=ours", "plan.critic_cost=true"]
    ours change anchored: ["model.method=ours", "plan.anchor_cost=true"]
