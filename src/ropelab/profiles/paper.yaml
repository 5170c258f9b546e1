# The paper's settings (docs/paper.md §2, §6, §7, §8): meant for a GPU machine.
data:
  trajectories: 20000   # paper: 20,000 trajectories x 10 actions = 200k transitions
  length: 10
  test_trajectories: 1000
  shard_trajectories: 100
train:
  epochs: 30            # paper
  batch_size: 128       # paper: 127 negatives
  lr: 0.001
  weight_decay: 0.000001
  num_workers: 4
plan:
  candidates: 100       # CFM
  actions: 20           # paper
eval:
  episodes: 1000        # CFM evaluated 1,000 episodes per goal
  oracle_candidates: 100
study:
  dr: true
