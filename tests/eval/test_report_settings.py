"""The report's settings line: a row's parts read as their YAML spelling."""

from __future__ import annotations

from ropelab.config import parse_method_config, to_dict
from ropelab.report.loaders import Evaluations
from ropelab.report.sections import settings_line


def test_a_rows_parts_are_listed_as_their_yaml_spelling():
    terms = {"info_nce": {}, "segmenter": {"width": 8}, "change": {"weight": 1.0, "head": 512}}
    config = to_dict(parse_method_config({"method": "ours", "terms": terms}))
    row = Evaluations("model", [{"method": "ours", "method_config": config, "train_seed": 0}])
    line = settings_line("ours seg", row, {})
    assert "'segmenter': {'weight': 1.0, 'width': 8, 'pos_weight': 10.0}" in line, line
    assert "Config(" not in line  # no dataclass repr
