"""ropelab: learning to manipulate a rope from pixels with contrastive latent dynamics.

The pipeline is sim -> collect -> train -> eval -> report (docs/architecture.md).

Importing ropelab registers the gymnasium environment `ropelab/Rope-v0` (as gymnasium's own
environments are registered by importing gymnasium), so `import gymnasium, ropelab` is enough
for `gymnasium.make("ropelab/Rope-v0")`; without the import, `gymnasium.make(
"ropelab:ropelab/Rope-v0")` has gymnasium import ropelab first. The registration names the
class by its import path, so MuJoCo is loaded only when an environment is made.
"""

import gymnasium

__version__ = "0.1.0"

ENV_ID = "ropelab/Rope-v0"
MAX_EPISODE_STEPS = 20  # the paper's evaluation episodes take 20 actions

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="ropelab.sim.env:RopeEnv",
                       max_episode_steps=MAX_EPISODE_STEPS)
