# The whole study (all methods, with and without DR) in about an hour on a 2-core CPU, still
# showing real learning. Sizes: see docs/results.md ("profiles").
data:
  trajectories: 600
  length: 10
  test_trajectories: 60
train:
  epochs: 5
  batch_size: 128
plan:
  candidates: 100
  actions: 20
eval:
  episodes: 10
  oracle_candidates: 20
study:
  dr: true
