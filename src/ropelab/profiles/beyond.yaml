# Beyond the paper: what makes a rope representation plan well. quick's data, training, plan
# and evaluation settings (no DR), so run it in a copy of a finished quick study to reuse every
# quick stage of the no-DR condition:
#   cp -r study-quick study-beyond && ropelab reproduce --profile beyond --out study-beyond
# Extra rows: multi-step CEM planning (horizon 3 and 5), random-shift augmentation (±4 px, one
# shift per transition pair, or one per frame), and `oracle_cem`, the oracle with a CEM search
# over 3 true-simulator actions, which separates what the planner can do from what the model
# gets wrong; shifts per frame trained 20 epochs instead of 5; 64 rotated copies of each
# next frame as extra negatives (the term `rotation_negatives`), and the same run planning with
# its predictions projected onto the encoder's norm. Every row runs the same 30 episodes per goal (the oracles the first 15).
models:                 # beyond the paper, chosen on validation episodes (docs/results.md,
  planet:               # "Fair baselines"): the rope's pixels weigh more in the reconstruction
    rope_weight: 10
  autoencoder:
    rope_weight: 10
data:
  trajectories: 800
  length: 10
  test_trajectories: 80
  val_trajectories: 80      # as quick (its data set, so its stages, are quick's)
  confirm_trajectories: 150
train:
  epochs: 5
  batch_size: 128
plan:
  candidates: 100
  actions: 20
eval:
  episodes: 30
  oracle_candidates: 20 # oracle_cem / the cost ceilings keep K = 20; the rows of K = 100
  oracle_match: true    # get G against an oracle of their own K ("oracle K=100")
  oracle_episodes: 15   # as quick: the oracle rows (oracle_cem too) on the first 15 per goal
study:
  dr: false
  methods: ["ours", "cfm", "visual_forward"]
  controllers: ["random", "noop", "oracle", "oracle_cem"]
  diagnostics: true     # a table of representation diagnostics per run (~20 s each)
  seeds: [0, 1, 2]
  # Three training seeds for the paper's comparison (ours, cfm, their CEM h3 rows) and for
  # the best variant of ours (shifts per frame); one for the rest, so that the stages fit a
  # few hours on a 2-core fp32 CPU (the times: docs/results.md).
  single_seed_methods: ["visual_forward", "ours cem h5", "cfm cem h5", "ours shift4",
                        "cfm shift4",
                        "ours shift4 independent e20", "ours rot64", "ours rot64 projected"]
  variants:
    ours cem h3: ["model.method=ours", "plan.horizon=3", "plan.optimizer=cem"]
    ours cem h5: ["model.method=ours", "plan.horizon=5", "plan.optimizer=cem"]
    cfm cem h3: ["model.method=cfm", "plan.horizon=3", "plan.optimizer=cem"]
    cfm cem h5: ["model.method=cfm", "plan.horizon=5", "plan.optimizer=cem"]
    ours shift4: ["model.method=ours", "train.augment_shift=4"]
    ours shift4 independent: ["model.method=ours", "train.augment_shift=4",
                              "train.augment_pairs=independent"]
    cfm shift4: ["model.method=cfm", "train.augment_shift=4"]
    ours shift4 independent e20: ["model.method=ours", "train.augment_shift=4",
                                  "train.augment_pairs=independent", "train.epochs=20"]
    ours rot64: ["model.method=ours",
                 "model.terms={info_nce: {}, rotation_negatives: {count: 64}}"]
    ours rot64 projected: ["model.method=ours",
                           "model.terms={info_nce: {}, rotation_negatives: {count: 64}}",
                           "plan.project_predictions=true"]
