"""Study fixtures: `tiny_study`, the smallest real smoke study (study_helpers.TINY), built once
per test process for every module that reads it."""

from __future__ import annotations

import pytest

from study_helpers import TINY, smoke_study


@pytest.fixture(scope="session")
def tiny_study(tmp_path_factory):
    return smoke_study(tmp_path_factory, "study", TINY)
