# Seconds: every stage runs for real on a toy budget. For tests, not for numbers.
data:
  trajectories: 6
  length: 3
  test_trajectories: 4
  shard_trajectories: 3
models:                 # per method: trajectories of 3 actions hold windows of at most 3
  planet: {sequence_length: 3}
  ours: {sequence_length: 3}   # read only with encode_once
  cfm: {sequence_length: 3}
train:
  epochs: 1
  batch_size: 8
  max_steps_per_epoch: 2
  warmup_steps: 0
plan:
  candidates: 8
  actions: 2
eval:
  goals: ["90", "0", "random"]
  episodes: 1
  oracle_candidates: 8   # the planners' K (the oracle-K rule, study.plan)
study:                  # the action-ranking check of study.diagnostics: its test split's 4 states
  ranking_states: 4
  ranking_candidates: 4
