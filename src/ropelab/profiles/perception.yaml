# Beyond the paper: a planner that sees the rope where the colour threshold fails
# (docs/training.md, "Perception parts: privileged training").
# Conditions: clean and the hard visuals (dark ropes, bright textured tables, shadows,
# distractors); goals: the named ones and the shapes. Under hard, picks come from the
# simulator's segmentation for every row and the oracle alike (docs/evaluation.md).
# Rows, each labelled by what its training reads:
#   threshold (no label): ours, cfm, and `ours change anchored`, the best planner of `planning`,
#     whose descriptor is that of the colour-threshold mask;
#   privileged training (the stored masks, data.masks, are read by training only; planning
#     sees pixels): `ours seg change anchored`, the change head over the descriptor of a
#     learned segmenter's mask, and `ours swd true masks`, a descriptor head on the latent
#     that regresses φ of the true masks and is the planning cost itself.
# Every data set stores the masks (the frames are those of a collection without them); a row
# reads them only where a part asks. Smaller than `planning`: one seed, 400 trajectories.
#   ropelab reproduce --profile perception --out study-perception
data:
  trajectories: 400
  length: 10
  test_trajectories: 40
  val_trajectories: 40
  masks: true           # the simulator's rope masks beside the frames (privileged labels)
train:
  epochs: 5
  batch_size: 128
plan:
  candidates: 100
  actions: 20
eval:
  episodes: 10          # per goal, in each condition and goal set (benchmark.yaml's axes)
  oracle_candidates: 0  # every oracle searches the rows' K = 100, as in the benchmark
  oracle_episodes: 5    # the true-simulator searches on the first 5 per goal
study:
  conditions: [nodr, hard]   # clean and the hard visuals
  goal_sets: [named, shapes] # the paper's goals and the shapes
  methods: ["ours", "cfm"]
  controllers: ["random", "noop", "oracle", "oracle_sw"]
  seeds: [0]
  variants:             # model.terms: the parts beside InfoNCE (docs/training.md, "Parts")
    ours change anchored: ["model.method=ours",
                           "model.terms={info_nce: {}, change: {weight: 1.0, head: 512}}",
                           "plan.anchor_cost=true"]
    ours seg change anchored: ["model.method=ours", "model.terms={info_nce: {},
                               segmenter: {}, change: {weight: 1.0, head: 512}}",
                               "plan.anchor_cost=true"]
    ours swd true masks: ["model.method=ours", "model.terms={info_nce: {},
                          metric: {weight: 1.0, head: 128, mode: descriptor},
                          change: {weight: 1.0}, true_masks: {}}"]
