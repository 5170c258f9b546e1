"""The data set's on-disk API under its former one-module name, for code written against it.

The format and its jobs live in modules named for them: `layout` (the format, file names,
shapes, the manifest), `identity` (what decides the bytes: `config_id`, `key_view`),
`sim_version` (the MuJoCo release check), `shards` (atomic writing and verification) and
`readers` (`open_dataset`, memory-mapped splits). ropelab's own modules import from those;
this module only re-exports them, so `ropelab.data.storage.open_dataset` and the rest keep
working for users.
"""

from ropelab.data.identity import (NOT_IDENTITY, check_config_match, collection_config,
                                   config_id, identity, key_view, recorded)
from ropelab.data.layout import (ARRAYS, BRANCH_ARRAYS, DR_FILE, DTYPES, FORMAT, GOALS_FILE,
                                 MANIFEST, PLANNER_ARRAYS, PLANNER_POLICY, SHARD_META, SPLITS,
                                 branch_count, expected_shapes, planner_driven, read_manifest,
                                 shard_files, shard_name, write_manifest)
from ropelab.data.readers import Dataset, SplitArrays, open_dataset
from ropelab.data.shards import (TMP_PREFIX, TMP_SUFFIX, check_shard, make_temp_shard,
                                 remove_temp_shards, write_shard)
from ropelab.data.sim_version import (check_dataset_simulator, check_simulator,
                                      collected_mujoco, describe_simulator, installed_mujoco,
                                      simulator_record)

__all__ = [
    "ARRAYS", "BRANCH_ARRAYS", "DR_FILE", "DTYPES", "FORMAT", "GOALS_FILE", "MANIFEST",
    "NOT_IDENTITY", "PLANNER_ARRAYS", "PLANNER_POLICY", "SHARD_META", "SPLITS", "TMP_PREFIX",
    "TMP_SUFFIX", "Dataset", "SplitArrays", "branch_count", "check_config_match",
    "check_dataset_simulator", "check_shard", "check_simulator", "collected_mujoco",
    "collection_config", "config_id", "describe_simulator", "expected_shapes", "identity",
    "installed_mujoco", "key_view", "make_temp_shard", "open_dataset", "planner_driven",
    "read_manifest", "recorded", "remove_temp_shards", "shard_files", "shard_name",
    "simulator_record", "write_manifest", "write_shard"]
