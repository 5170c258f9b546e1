"""`ropelab reproduce` end to end on a toy budget (the tiny study), its resumption, and
`ropelab report`; the report's own helpers."""

import json

from ropelab.cli import main
from ropelab.report import markdown_to_html
from ropelab.report.paper import TABLES, methods_in_paper
from ropelab.report.sections import table_rows
from ropelab.stages import run_reproduce as reproduce
from study_helpers import TINY


def test_study_writes_report_with_table_and_timings(tiny_study):
    md = (tiny_study / "report.md").read_text()
    assert "Table 1" in md and "| cfm |" in md and "| noop |" in md
    assert "(1.89)" in md  # the paper's value beside ours (cfm, 90°)
    assert "Wall time of every stage" in md and "train/cfm/nodr" in md
    html = (tiny_study / "report.html").read_text()
    assert html.startswith("<!doctype html>") and "data:image/png;base64," in html
    stages = json.loads((tiny_study / "stages.json").read_text())
    assert set(stages) == {"collect/nodr", "train/cfm/nodr", "eval/noop/nodr", "eval/cfm/nodr"}


def test_rerun_skips_finished_stages(tiny_study):
    before = json.loads((tiny_study / "stages.json").read_text())
    reproduce("smoke", tiny_study, TINY)
    assert json.loads((tiny_study / "stages.json").read_text()) == before


def test_report_regenerates_from_saved_files(tiny_study):
    """`ropelab report` in-process (tests/test_cli.py runs the verb in a fresh interpreter):
    the same report.md from the study's files alone."""
    before = (tiny_study / "report.md").read_text()
    (tiny_study / "report.md").unlink()
    assert main(["report", str(tiny_study)]) == 0
    assert (tiny_study / "report.md").read_text() == before


def test_report_of_a_non_study_is_exit_2(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a study directory" in err[0]


def test_markdown_to_html_tables_and_missing_images(tmp_path):
    page = markdown_to_html("# T\n\n| a | b |\n|---|---|\n| 1 | **2** |\n\n![x](nope.png)\n",
                            tmp_path)
    assert "<h1>T</h1>" in page and "<td><b>2</b></td>" in page and "nope.png" in page


def test_table_rows_come_from_the_methods_run():
    """The paper's rows in its order, then methods the paper lacks (every table), then the
    controllers (Tables 1-2): a method that ran is never left out."""
    kinds = {"oracle": "controller", "mine": "model", "ours": "model", "noop": "controller",
             "cfm": "model", "planet": "model", "other": "model"}
    in_paper = methods_in_paper()
    table1 = list(TABLES["table1"].rows)
    assert table_rows(kinds, table1, in_paper, ["other", "mine"], True) == [
        "planet", "cfm", "ours", "other", "mine", "noop", "oracle"]
    table3 = list(TABLES["table3"].rows)
    assert table_rows(kinds, table3, in_paper, ["mine"], False) == ["cfm", "ours", "mine",
                                                                    "other"]
