# Paper Table 3 (encoder ablation, no DR, everything else equal): final geom error.
# In ropelab `cfm` and `ours` differ only in the encoder, so their Table-1 runs are the ablation.
title: "Table 3 - encoder ablation"
columns: ["90", "0", "135", "45", "random"]
rows:
  cfm: [1.8, 0.5, 1.3, 2.2, 1.5]
  ours: [1.0, 0.4, 0.6, 1.0, 1.4]
