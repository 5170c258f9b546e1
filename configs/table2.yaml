# Paper Table 2 (rope with domain randomization): final geom error, lower is better.
title: "Table 2 - rope with DR"
columns: ["90", "0", "135", "45", "random"]
rows:
  visual_forward: [5.28, 2.60, 4.07, 4.47, 4.59]
  autoencoder: [2.23, 1.79, 2.16, 2.05, 3.16]
  planet: [2.22, 1.79, 2.12, 2.07, 2.80]
  cfm: [1.13, 0.68, 0.82, 0.92, 1.38]
  ours: [0.83, 0.47, 0.51, 0.73, 1.37]
