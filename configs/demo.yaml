# The README's main job: ours and cfm against the reference controllers on the no-DR goals,
# Table 1's layout, in about 10 minutes on a 2-core CPU. How the sizes were chosen: see
# docs/results.md ("Profiles").
data:
  trajectories: 800     # 8,000 transitions: ~85 s to collect on 2 cores
  length: 10
  test_trajectories: 80
train:
  epochs: 5             # ~310 steps of batch 128; the contrastive loss leaves chance at ~50-80
  batch_size: 128
plan:
  candidates: 100       # CFM
  actions: 20           # paper
eval:
  episodes: 10          # per goal: 50 paired episodes per row
  oracle_candidates: 20 # the oracle's K (it simulates every candidate: ~6 s per episode)
study:
  methods: ["ours", "cfm"]
  controllers: ["random", "noop", "oracle"]
  dr: false
