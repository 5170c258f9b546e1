"""ropelab.data — the data set: collection, on-disk format, verification, torch views.

`collect` (parallel, resumable), `verify`, `show` and the format (`layout`, with `identity`,
`sim_version`, `shards` and `readers`) need no torch; the torch views live in
`ropelab.data.datasets` (imported on demand, so collection workers start without loading
torch).
"""

from ropelab.data.collect import collect
from ropelab.data.readers import Dataset, SplitArrays, open_dataset
from ropelab.data.verify import verify

__all__ = ["collect", "verify", "open_dataset", "Dataset", "SplitArrays"]
