# Beyond the paper: a planner that sees the rope where the colour threshold fails
# (docs/results.md, "A planner that sees the rope"; docs/training.md, "Perception parts").
# Conditions: clean and the hard visuals (dark ropes, bright textured tables, shadows,
# distractors); goals: the named ones and the shapes. Under hard, picks come from the
# simulator's segmentation for every row and the oracle alike (docs/evaluation.md).
# Rows, each labelled by what its training reads:
#   self-supervised (no label): ours and cfm (the paper's latent planners), `ours change
#     anchored` (ours's run planned with the threshold descriptor plus its learned change:
#     the best planner of `planning`), and `ours critic` (ours's run planned with its goal
#     critic's score, trained by InfoNCE on frames k steps later: docs/training.md, "The goal
#     critic");
#   privileged training (the stored masks, data.masks, are read by training only; planning
#     sees pixels): `ours seg change anchored`, the change head over the descriptor of a
#     learned segmenter's mask.
# demo's budget (500 trajectories, 3 epochs, encode_once, K = 20), one training seed, so that
# both conditions, both goal sets and the confirmation draw fit a 2-core fp32 CPU in about an
# hour (the stage times: docs/benchmarks.md). Resumable:
#   ropelab reproduce --profile perception --out study-perception --confirm
# Three seeds for ours's run and the segmenter's (cfm and the critic keep one; ~100 min
# estimated, not yet run to the end): add --set 'study.seeds=[0,1,2]'.
data:
  trajectories: 500     # 5,000 transitions
  length: 10
  test_trajectories: 50
  val_trajectories: 50      # checkpoint choice and the screens read these, not the test split
  confirm_trajectories: 72  # the confirmation draw: a start of its own for each of 12 x 6
  masks: true           # the simulator's rope masks beside the frames (privileged labels)
train:
  epochs: 3
  batch_size: 128
plan:
  candidates: 20        # K, matched by every oracle's (oracle_candidates)
  actions: 20
eval:
  episodes: 6           # per goal: 30 named and 72 shape episodes per row and condition
  oracle_candidates: 20 # the rows' K
  oracle_episodes: 4    # the true-simulator searches on the first 4 per goal
models:
  ours:                 # ours's run carries a change head and a goal critic, both on detached
    encode_once: true   # latents (as in demo), so ours's encoder and dynamics are what they
    terms:              # are without them and `ours change anchored` and `ours critic` plan
      info_nce: {}      # with the same run
      change: {weight: 1.0, head: 512}
      critic: {}
  cfm:
    encode_once: true
study:
  conditions: [nodr, hard]   # clean and the hard visuals
  goal_sets: [named, shapes] # the paper's goals and the shapes
  methods: ["ours", "cfm"]
  controllers: ["noop", "oracle", "oracle_sw"]
  seeds: [0]            # the threshold and segmenter planners' runs (ours, its variants)
  single_seed_methods: ["cfm", "ours critic"]  # one seed even with more: the rows that plan worst
  variants:             # model.terms: the parts beside InfoNCE (docs/training.md, "Parts")
    ours change anchored: ["model.method=ours", "plan.anchor_cost=true"]
    ours critic: ["model.method=ours", "plan.critic_cost=true"]
    ours seg change anchored: ["model.method=ours", "model.terms={info_nce: {},
                               segmenter: {}, change: {weight: 1.0, head: 512}}",
                               "plan.anchor_cost=true"]
  benchmark_reference: ours change anchored  # the report's "− ours change anchored (m)"
  confirm_seed: 1       # --confirm: the rows again, on episodes nothing was chosen on (and
  confirm_rows: ["ours", "cfm", "ours change anchored", "ours critic",  # noop and oracle);
                 "ours seg change anchored", "oracle_sw"]  # oracle_sw: the sw cost's ceiling
