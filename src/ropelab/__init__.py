"""ropelab: learning to manipulate a rope from pixels with contrastive latent dynamics.

The pipeline is sim -> collect -> train -> eval -> report; see DESIGN in the README.
"""

__version__ = "0.1.0"
