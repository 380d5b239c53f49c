"""Touchdown tables for the CLI: ``success`` and ``clean`` side by side, and the medians.

Every command that prints success rates (``landing eval``, ``run``, ``matrix``, ``sweep``)
prints this table under its own: one row per controller (or simulator), scenario and noise
level, from the ``metrics`` summaries of :func:`landing.evaluation.summarize`.
"""

from __future__ import annotations

from typing import Any, Iterable

__all__ = ["touchdown_rows", "print_touchdown_table", "cell_text"]

# success / clean [%]; medians: vertical and horizontal speed at first contact [m/s], tilt [deg],
# peak normal force [N], final offset [m]; shares of trials bounced / slid off / tipped [%];
# agreement of the engine's first contact with the paper's touchdown [%]; a heaving deck's own
# vertical speed at the first contact / its mean over the trial until then [m/s] (medians; "-" on
# a deck that does not heave): a touchdown timed to a quiescent period has the first below the second
COLUMNS = ("succ", "clean", "v_z", "v_xy", "tilt", "F_pk", "offs", "bnc", "slid", "tip", "agr", "heave")


def _median(m: dict[str, Any], key: str, fmt: str = "{:.2f}") -> str:
    v = (m.get(key) or {}).get("median")
    return "-" if v is None else fmt.format(v)


def cell_text(m: dict[str, Any]) -> list[str]:
    """The table cells of one summary (a scenario x noise level of one controller)."""
    if "clean_rate" not in m:
        return [f"{100 * m['success_rate']:.1f}"] + ["-"] * (len(COLUMNS) - 1)
    return [f"{100 * m['success_rate']:.1f}", f"{100 * m['clean_rate']:.1f}", _median(m, "v_down_m_s"),
            _median(m, "v_horizontal_m_s"), _median(m, "tilt_deg", "{:.1f}"), _median(m, "peak_force_n", "{:.1f}"),
            _median(m, "final_offset_m"), f"{100 * m['bounced_rate']:.0f}", f"{100 * m['slid_off_rate']:.0f}",
            f"{100 * m['tipped_rate']:.0f}", f"{100 * m['first_contact_agreement']:.0f}", _heave(m)]


def _heave(m: dict[str, Any]) -> str:
    at, mean = ((m.get(k) or {}).get("median") for k in ("deck_heave_m_s", "deck_heave_mean_m_s"))
    if at is None or mean is None or mean < 1e-6:
        return "-"
    return f"{at:.2f}/{mean:.2f}"


def touchdown_rows(results: dict[str, Any]) -> Iterable[tuple[str, str, str, dict[str, Any]]]:
    """(label, scenario, level, summary) of ``{label: evaluate() result}``."""
    for label, res in results.items():
        for scen, levels in res.get("metrics", {}).items():
            for level, m in levels.items():
                yield label, scen, level, m


def print_touchdown_table(rows: Iterable[tuple[str, str, str, dict[str, Any]]], title: str,
                          label: str = "controller") -> None:
    """Print the rows (label, scenario, level, summary) as one rich table."""
    from rich import box
    from rich.console import Console
    from rich.table import Table

    from rich.markup import escape

    table = Table(title=escape(title), box=box.SIMPLE_HEAD, padding=(0, 1), collapse_padding=True)
    for col in (label, "scenario", "noise"):
        table.add_column(col, no_wrap=True)
    for col in COLUMNS:
        table.add_column(col, justify="right", no_wrap=True)
    for name, scen, level, m in rows:
        table.add_row(name, scen, {"noiseless": "none", "noisy": "paper"}.get(level, level), *cell_text(m))
    console = Console()
    if not console.is_terminal:  # a file or a pipe: no terminal width to fit
        console = Console(width=max(console.width, 120))
    console.print(table)
