"""The paper's Tables 1-3 (final geom error, lower is better; docs/paper.md), and which study
condition each table of the report is built from."""

from __future__ import annotations

from dataclasses import dataclass

from ropelab.task import PAPER_GOALS


@dataclass(frozen=True)
class PaperTable:
    """One table of the report: its study condition, title, whether it shows the reference
    controllers (and curves, Figure 5, traces, diagnostics), and the paper's numbers."""

    condition: str  # "nodr" | "dr"
    title: str
    full: bool
    rows: dict[str, tuple[float, ...]]  # method -> value per goal, PAPER_GOALS order

    def numbers(self) -> dict[str, dict[str, float]]:
        """method -> goal -> the paper's value, in the paper's row order."""
        return {m: dict(zip(PAPER_GOALS, values)) for m, values in self.rows.items()}


TABLES = {
    "table1": PaperTable("nodr", "Table 1 — rope (no DR)", True, {
        "visual_forward": (2.38, 2.09, 2.10, 2.29, 1.52),
        "autoencoder": (1.96, 1.72, 1.85, 2.11, 4.30),
        "planet": (2.58, 1.81, 2.18, 2.31, 3.03),
        "cfm": (1.89, 0.58, 1.34, 2.29, 1.52),
        "ours": (1.07, 0.48, 0.62, 1.01, 1.40)}),
    "table2": PaperTable(
        "dr", "Table 2 — rope with domain randomization (trained on DR data, evaluated on DR "
        "episodes)", True, {
            "visual_forward": (5.28, 2.60, 4.07, 4.47, 4.59),
            "autoencoder": (2.23, 1.79, 2.16, 2.05, 3.16),
            "planet": (2.22, 1.79, 2.12, 2.07, 2.80),
            "cfm": (1.13, 0.68, 0.82, 0.92, 1.38),
            "ours": (0.83, 0.47, 0.51, 0.73, 1.37)}),
    # In ropelab `cfm` and `ours` differ only in the encoder, so their Table-1 runs are the
    # encoder ablation.
    "table3": PaperTable("nodr", "Table 3 — encoder ablation (six-conv CFM encoder vs ResNet, "
                         "all else equal)", False, {
                             "cfm": (1.8, 0.5, 1.3, 2.2, 1.5),
                             "ours": (1.0, 0.4, 0.6, 1.0, 1.4)}),
}


def methods_in_paper() -> set[str]:
    """Every method any of the paper's tables has."""
    return {m for table in TABLES.values() for m in table.rows}
