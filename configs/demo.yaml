# The README's main job: ours and cfm against the reference controllers on the no-DR goals,
# Table 1's layout, in about 15 minutes on a 2-core CPU. Sizes: see docs/results.md ("profiles").
data:
  trajectories: 400
  length: 10
  test_trajectories: 40
train:
  epochs: 4
  batch_size: 128
plan:
  candidates: 100
  actions: 20
eval:
  episodes: 8
  oracle_candidates: 20
study:
  methods: ["ours", "cfm"]
  controllers: ["random", "noop", "oracle"]
  dr: false
