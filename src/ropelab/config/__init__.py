"""Typed configuration: one dataclass per concern, loaded from YAML/JSON and CLI overrides.

A torch-free leaf: importing it loads no model, no simulator and no plugin.
- `config.sections`: SimConfig, RandomizationConfig, DataConfig, TrainConfig, PlanConfig,
  EvalConfig, StudyConfig and `Config`, which holds them;
- `config.methods`: the built-in methods' settings, registered by name;
- `config.base`: MethodConfig and the method-config registry, typed parsing, `config_hash`,
  `field_docs`;
- `config.loading`: files, the built-in profiles, `section.field=value` overrides.
"""

from ropelab.config.base import (DEFAULT_METHOD, MethodConfig, builtin_method_names,
                                 config_hash, default_method_config, field_docs, from_dict,
                                 key_neutral, method_config_class, method_names,
                                 parse_method_config, register_method_config, to_dict)
from ropelab.config.loading import (apply_overrides, config_from_dict, load_config,
                                    load_profile, profile_names, save_config)
from ropelab.config.methods import (AutoencoderConfig, ContrastiveConfig, PlanetConfig,
                                    VisualForwardConfig)
from ropelab.config.sections import (Config, DataConfig, EvalConfig, PlanConfig,
                                     RandomizationConfig, SimConfig, StudyConfig, TrainConfig)

__all__ = [
    "DEFAULT_METHOD", "AutoencoderConfig", "Config", "ContrastiveConfig", "DataConfig",
    "EvalConfig", "MethodConfig", "PlanConfig", "PlanetConfig", "RandomizationConfig",
    "SimConfig", "StudyConfig", "TrainConfig", "VisualForwardConfig", "apply_overrides",
    "builtin_method_names", "config_from_dict", "config_hash", "default_method_config",
    "field_docs", "from_dict", "key_neutral", "load_config", "load_profile",
    "method_config_class", "method_names", "parse_method_config", "profile_names",
    "register_method_config", "save_config", "to_dict",
]
