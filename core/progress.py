"""Rich progress display for training and evaluation (silent when disabled, e.g. with --json)."""

from __future__ import annotations

import sys
import time
from typing import Any


class Progress:
    """Context manager; ``training`` and ``evaluation`` are the callbacks the library takes."""

    def __init__(self, enabled: bool = True, refresh_s: float = 0.25) -> None:
        self.enabled = enabled and sys.stderr.isatty() or (enabled and _force())
        self.refresh_s = refresh_s
        self._last = 0.0
        self._live: Any = None
        self._eval_done: dict[tuple[str, str], int] = {}
        self._t0 = time.perf_counter()
        self._episodes0: int | None = None

    def __enter__(self) -> Progress:
        if self.enabled:
            from rich.console import Console
            from rich.live import Live

            self._live = Live(console=Console(stderr=True), refresh_per_second=4, transient=True)
            self._live.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._live is not None:
            self._live.__exit__(*exc)

    def _due(self) -> bool:
        now = time.perf_counter()
        if now - self._last < self.refresh_s:
            return False
        self._last = now
        return True

    def training(self, progress: list[Any], wall_s: float) -> None:
        if self._live is None or not self._due():
            return
        from rich.table import Table

        total = sum(p.total_episodes for p in progress)
        if self._episodes0 is None:
            self._episodes0 = total
        rate = (total - self._episodes0) / max(time.perf_counter() - self._t0, 1e-9)
        table = Table(title=f"training: {total} episodes, {rate:.1f} episodes/s, {wall_s:.0f} s")
        for col in ("seed", "curriculum step", "episode in step", "epsilon", "success (last 100)", "state"):
            table.add_column(col, justify="right")
        for p in progress:
            eps = p.epsilon
            state = "done" if p.finished else ("capped" if p.capped else "training")
            table.add_row(str(p.seed), str(p.step), str(p.episodes_done), f"{eps:.3f}",
                          f"{sum(p.successes)}", state)
        self._live.update(table)

    def evaluation(self, scenario: str, level: str, n: int) -> None:
        key = (scenario, level)
        self._eval_done[key] = self._eval_done.get(key, 0) + n
        if self._live is None:
            return
        done = sum(self._eval_done.values())
        self._live.update(f"evaluating: {scenario} ({level}), {done} trials done, "
                          f"{time.perf_counter() - self._t0:.0f} s")


def _force() -> bool:
    import os

    return os.environ.get("LANDING_PROGRESS") == "1"
