# The README's main job: ours and cfm against the reference controllers on the no-DR goals,
# Table 1's layout, and ours's run planned with the learned change (`ours change anchored`).
# Sized for about 10 minutes on a 2-core fp32-only CPU; docs/benchmarks.md has the measured
# time per machine and docs/results.md ("demo") what the smaller budget costs.
data:
  trajectories: 500     # 5,000 transitions
  length: 10
  test_trajectories: 50
train:
  epochs: 3             # about 117 steps of batch 128
  batch_size: 128
plan:
  candidates: 20        # K: matched by the oracle's (the oracle-K rule, study.plan), which
  actions: 20           # simulates every candidate; CFM's K = 100 would cost the oracle 5x
eval:
  episodes: 10          # per goal: 50 paired episodes per row, 10 start states
  oracle_candidates: 20 # the planners' K: G = 1 is a reference that searches as wide
  oracle_episodes: 7    # the oracle (and so G) on the first 7 per goal: 35 episodes, 7 starts
models:
  ours:                 # a change head beside ours (docs/training.md, "The change head"): it
    encode_once: true   # reads detached latents, so ours's encoder, dynamics and row are what
    terms:              # they are without it (tested); the row below plans with the same run
      info_nce: {}
      change: {weight: 1.0, head: 512}
  cfm:                  # encode_once: each frame encoded once per batch, the lever that
    encode_once: true   # makes training fit a 2-core fp32 CPU (docs/training.md, "encode_once")
study:
  methods: ["ours", "cfm"]
  controllers: ["random", "noop", "oracle"]
  dr: false
  variants:             # ours's run, planned with the sw cost anchored at the observed frames
    ours change anchored: ["model.method=ours", "plan.anchor_cost=true"]
