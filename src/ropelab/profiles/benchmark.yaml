# The benchmark (docs/evaluation.md, "The benchmark"): the headline rows on clean and hard
# visuals, toward the named goals and the shapes, with G, success rates and start counts,
# confirmed on episodes nothing was chosen on. quick's data, training and planner settings (its
# clean runs are quick's), with 5 episodes per goal so that both conditions, both goal sets
# and the confirmation draw fit about 6 h of stages on a 2-core fp32 CPU (the estimate:
# docs/evaluation.md, "The benchmark"; `ropelab reproduce` logs it first). Resumable:
#   ropelab reproduce --profile benchmark --out study-benchmark --confirm
# Every TABLE (condition x goal set) runs its own episode list, shared by every row and the
# oracles; the report's benchmark table puts the four side by side, from the confirmation draw.
models:                 # as quick's (not trained here)
  planet:
    rope_weight: 10
  autoencoder:
    rope_weight: 10
data:
  trajectories: 800     # 8,000 transitions per condition
  length: 10
  test_trajectories: 80
  val_trajectories: 80      # checkpoint choice and the screens read these, not the test split
  confirm_trajectories: 150 # quick's: the confirmation draw's starts, one per episode
train:
  epochs: 5
  batch_size: 128
plan:
  candidates: 100
  actions: 20
eval:
  episodes: 5           # per goal: 25 named and 60 shape episodes per row and condition
  oracle_candidates: 0  # every oracle searches the rows' K = 100: no matched oracle needed
  oracle_episodes: 3    # the true-simulator searches on the first 3 per goal (G normalised
                        # on those: 15 named and 36 shape episodes per table)
study:
  conditions: [nodr, hard]   # clean (the paper's visuals) and the hard visuals
  goal_sets: [named, shapes] # the paper's goals and the shapes, each in results/COND[-SET]/
  methods: ["ours", "cfm", "visual_forward"]
  controllers: ["noop", "oracle", "oracle_sw"]
  seeds: [0, 1, 2]
  single_seed_methods: ["cfm", "visual_forward"]  # one seed each (budget)
  variants:             # planning.yaml's best row, spelled as there
    ours change anchored: ["model.method=ours",
                           "model.terms={info_nce: {}, change: {weight: 1.0, head: 512}}",
                           "plan.anchor_cost=true"]
  confirm_seed: 1       # --confirm: every row below again, on episodes nothing was chosen on
  confirm_rows: ["ours", "cfm", "visual_forward", "ours change anchored", "oracle_sw"]
