# Beyond the paper: a latent distance worth planning with (docs/results.md, "planning").
# quick's data, training, plan and evaluation settings without DR, as `beyond`.
# The check: the image costs with true dynamics (oracle_sw, oracle_blur4, oracle_pixel,
# oracle_xor), every trained row with true dynamics and its own cost (`latent_oracle`: the
# ceiling of that cost), and the diagnostics with the action-ranking check.
# The levers, rows of ours: the metric term (from the images alone: a head on the latent
# regresses the sliced-Wasserstein descriptor of the rope masks, for frames and for the forward
# model's predictions; `pairs` mode regresses pairwise distances on the latent itself instead),
# the no-op candidate; the change term (the head trained on the descriptor change a drag makes)
# and, sharing its runs, the cost anchored at the observed frames; the change head (an MLP from
# (z, a) to the descriptor change, planned with the anchored cost: the best row) and its control
# on an untrained latent; the change head on same-state branches (at the same number of
# simulated drags: 200 x 10 states x 4 drags against 800 x 10; and its control at the same
# number of states, 200 x 10 random drags) and on planner-collected data (half the
# trajectories driven by `ours change anchored`'s planner, the same total); and visual_forward
# planning its predicted images with the sw cost instead of the pixel error.
# Every row runs the same 30 episodes per goal (the oracles the first 15); the headline rows
# also toward the shapes (study.goal_sets). Resumable:
#   ropelab reproduce --profile planning --out study-planning
models:                 # as quick's (not trained here)
  planet:
    rope_weight: 10
  autoencoder:
    rope_weight: 10
data:
  trajectories: 800
  length: 10
  test_trajectories: 80
  val_trajectories: 80      # checkpoint choice and the screens read these, not the test split
  confirm_trajectories: 150 # the confirmation draw (--confirm): a start for each of 5 x 30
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
  oracle_episodes: 15
study:
  dr: false
  # the shapes condition: the headline rows (with noop and the oracles) again toward the
  # shape goals (task.GOAL_SETS), on 30 episodes per shape of their own, in results/nodr-shapes/;
  # their confirmation draw takes the 150 confirm starts as 12 per shape
  goal_sets: [named, shapes]
  goal_set_rows: ["ours", "cfm", "visual_forward", "ours change anchored", "oracle_sw"]
  methods: ["ours", "cfm", "visual_forward"]
  controllers: ["random", "noop", "oracle", "oracle_sw", "oracle_blur4", "oracle_pixel",
                "oracle_xor"]
  latent_oracle: true   # every trained row also with true dynamics and its own cost
  diagnostics: true     # the action-ranking check among them
  seeds: [0, 1, 2]
  confirm_seed: 1       # --confirm: the rows docs quote, on episodes nothing was chosen on
  confirm_rows: ["ours", "cfm", "visual_forward", "ours change anchored",
                 "ours change anchored untrained", "visual_forward sw", "ours latent_oracle",
                 "oracle_sw"]
  single_seed_methods: ["cfm", "visual_forward", "visual_forward sw", "ours sw", "ours swd noop",
                        "ours change anchored untrained", "ours change anchored branches",
                        "ours change anchored 200 states", "ours change anchored planner data"]
  variants:             # model.terms: the parts beside InfoNCE (docs/training.md, "Parts")
    ours swd: ["model.method=ours",
               "model.terms={info_nce: {}, metric: {weight: 1.0, head: 128, mode: descriptor}}"]
    ours sw: ["model.method=ours", "model.terms={info_nce: {}, metric: {weight: 1.0}}"]
    ours swd noop: ["model.method=ours", "model.terms={info_nce: {},
                    metric: {weight: 1.0, head: 128, mode: descriptor}}",
                    "plan.noop_candidate=true"]
    visual_forward sw: ["model.method=visual_forward", "model.cost=sw"]  # its images, sw cost
    ours swd change: ["model.method=ours", "model.terms={info_nce: {},
                      metric: {weight: 1.0, head: 128, mode: descriptor}, change: {weight: 1.0}}"]
    ours swd change anchored: ["model.method=ours", "model.terms={info_nce: {},
                               metric: {weight: 1.0, head: 128, mode: descriptor},
                               change: {weight: 1.0}}", "plan.anchor_cost=true"]
    ours change anchored: ["model.method=ours",
                           "model.terms={info_nce: {}, change: {weight: 1.0, head: 512}}",
                           "plan.anchor_cost=true"]
    ours change anchored untrained: ["model.method=ours", "model.terms={info_nce: {weight: 0.0},
                                     change: {weight: 1.0, head: 512}}", "plan.anchor_cost=true"]
    ours change anchored branches: ["model.method=ours", "model.terms={info_nce: {},
                                    change: {weight: 1.0, head: 512}, branch_negatives: {}}",
                                    "plan.anchor_cost=true",
                                    "data.trajectories=200", "data.branches=4"]
    ours change anchored 200 states: ["model.method=ours", "model.terms={info_nce: {},
                                      change: {weight: 1.0, head: 512}}",
                                      "plan.anchor_cost=true", "data.trajectories=200"]
    ours change anchored planner data: ["model.method=ours", "model.terms={info_nce: {},
                                        change: {weight: 1.0, head: 512}}",
                                        "plan.anchor_cost=true",
                                        "data.planner=@ours change anchored",
                                        "data.planner_trajectories=400"]
