# The whole study (all five methods, with and without DR) in about an hour on a 2-core CPU,
# still showing real learning. How the sizes were chosen: see docs/results.md ("Profiles").
data:
  trajectories: 800     # 8,000 transitions per condition
  length: 10
  test_trajectories: 80
train:
  epochs: 5             # ~310 steps of batch 128 per method
  batch_size: 128
plan:
  candidates: 100
  actions: 20
eval:
  episodes: 10
  oracle_candidates: 20
study:
  dr: true
