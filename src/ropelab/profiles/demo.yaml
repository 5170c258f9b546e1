# The README's main job: ours and cfm against the reference controllers on the no-DR goals,
# Table 1's layout, and ours's run planned with the learned change (`ours change anchored`).
# Sized to finish within ~25 minutes on a 2-core fp32-only CPU (Skylake-SP, estimated) and in
# ~8 on one with native bf16 (measured); what the smaller budget costs in quality against the
# earlier 800 x 10 x 5 epochs: docs/results.md ("Profiles").
data:
  trajectories: 500     # 5,000 transitions
  length: 10
  test_trajectories: 50
train:
  epochs: 3             # 117 steps of batch 128; the contrastive loss leaves chance at ~12 (LN)
  batch_size: 128
plan:
  candidates: 100       # CFM
  actions: 20           # paper
eval:
  episodes: 10          # per goal: 50 paired episodes per row
  oracle_candidates: 100 # the planners' K (the oracle-K rule, study.plan): 5x the drags of
  oracle_episodes: 5    # K = 20 per episode, so on the first 5 per goal (5 start states)
models:
  ours:                 # a change head beside ours (docs/training.md, "The change head"): it
    terms:              # reads detached latents, so ours's encoder, dynamics and row are what
      info_nce: {}      # they are without it (tested); the row below plans with the same run
      change: {weight: 1.0, head: 512}
study:
  methods: ["ours", "cfm"]
  controllers: ["random", "noop", "oracle"]
  dr: false
  variants:             # ours's run, planned with the sw cost anchored at the observed frames
    ours change anchored: ["model.method=ours", "plan.anchor_cost=true"]
