# Paper Table 1 (rope, no DR): final geom error, lower is better. Columns in the paper's order.
title: "Table 1 - rope"
columns: ["90", "0", "135", "45", "random"]
rows:
  visual_forward: [2.38, 2.09, 2.10, 2.29, 1.52]
  autoencoder: [1.96, 1.72, 1.85, 2.11, 4.30]
  planet: [2.58, 1.81, 2.18, 2.31, 3.03]
  cfm: [1.89, 0.58, 1.34, 2.29, 1.52]
  ours: [1.07, 0.48, 0.62, 1.01, 1.40]
