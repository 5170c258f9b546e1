"""ropelab.study: the study plan (`plan`: rows, stages and their directories, pure), its
execution (`run`: `Study`, `run_study`) and its cost estimate (`estimate`)."""

from ropelab.study.plan import CONDITIONS, Row, Stage, StudyPlan, scaling_label, seed_suffix
from ropelab.study.run import Study, resolve_profile, run_study

__all__ = ["CONDITIONS", "Row", "Stage", "Study", "StudyPlan", "resolve_profile", "run_study",
           "scaling_label", "seed_suffix"]
