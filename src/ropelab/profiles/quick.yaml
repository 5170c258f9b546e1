# The whole study (all five methods, with and without DR), aimed at 90 minutes on a 2-core CPU
# with native bf16 (an fp32-only CPU takes several times longer; the times per machine are in
# docs/benchmarks.md, and `ropelab doctor` estimates yours), sized so that its tables can answer
# the paper's questions:
# three training seeds for the two contrastive methods (Table 3 is ours vs cfm), 30 paired
# episodes per goal. How the sizes were chosen: docs/results.md ("Profiles").
models:                 # beyond the paper, chosen on validation episodes (docs/results.md,
  planet:               # "Fair baselines"): the rope's pixels weigh more in the reconstruction
    rope_weight: 10
  autoencoder:
    rope_weight: 10
data:
  trajectories: 800     # 8,000 transitions per condition
  length: 10
  test_trajectories: 80
  val_trajectories: 80      # checkpoint choice and the screens read these, not the test split
  confirm_trajectories: 150 # the confirmation draw (--confirm): a start for each of 5 x 30
train:
  epochs: 5             # ~310 steps of batch 128 per method
  batch_size: 128
plan:
  candidates: 100
  actions: 20
eval:
  episodes: 30          # per goal: 150 paired episodes per row and condition
  oracle_candidates: 20 # as beyond, whose oracle_cem shares this K; the rows of K = 100
  oracle_match: true    # get G against an oracle of their own K ("oracle K=100")
  oracle_episodes: 15   # the oracle on the first 15 per goal (~2.6 s an episode on the bf16
                        # Xeon): G is normalised on those 75 episodes per condition
study:
  dr: true
  seeds: [0, 1, 2]
  single_seed_methods: ["visual_forward", "autoencoder", "planet"]  # one seed each (budget)
  confirm_seed: 1       # --confirm: every row again, on episodes nothing was chosen on
