# Scaling: gap closure G against training transitions (2k, 4k, 8k, 16k, 32k) for ours, cfm and
# the visual forward model, without DR. Every size is the first N transitions of one 32k data
# set (shards are seed-pure, so the sizes are nested) and trains for quick's 5 epochs: the same
# gradient steps per transition, so a run's cost grows with its data. Evaluation: 20 paired
# episodes per goal for every row, the oracle (K = 100) on the same episodes. Resumable; the
# estimate `reproduce` logs at its start says how long the stages left take here.
#   ropelab reproduce --profile scaling --out study-scaling
# More seeds where there is time: --set study.seeds=[0,1,2]
data:
  trajectories: 3200    # 32,000 training transitions; the scaling rows use its first N
  length: 10
  test_trajectories: 80 # quick's held-out split (the same 800 transitions for every size)
train:
  epochs: 5
  batch_size: 128
plan:
  candidates: 100
  actions: 20
eval:
  episodes: 20
  oracle_candidates: 100 # the planners' K (the oracle-K rule, study.plan)
study:
  dr: false
  methods: ["ours", "cfm", "visual_forward"]
  controllers: ["random", "noop", "oracle"]
  seeds: [0]
  scaling: [2000, 4000, 8000, 16000, 32000]
