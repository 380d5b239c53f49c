"""Evaluation cells side by side in worker processes (``[eval] workers``, ``--workers N``).

A cell is one scenario at one noise level. Its trials come from the streams of
:func:`landing.evaluation.trial_seed` and the cell's own batches, so a cell computed in a worker
is the same as in the parent, number for number: ``workers`` changes wall time, never a result
(``tests/test_cells.py``). Workers are spawned (no forked simulator, numba or thread state), live
for one call of :func:`map_cells`, and build the registry of the installed plugins (entry
points); a component registered only in the parent process (an injected registry) needs
``workers = 1``.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from typing import Any, Callable

__all__ = ["map_cells", "merge_results"]

_REGISTRY: Any = None


def _call(fn: Callable[..., Any], args: tuple[Any, ...]) -> Any:
    global _REGISTRY
    if _REGISTRY is None:
        from .registry import build_registry

        _REGISTRY = build_registry()
    return fn(_REGISTRY, *args)


def map_cells(registry: Any, workers: int, fn: Callable[..., Any], tasks: list[tuple[Any, ...]],
              on_done: Callable[[tuple[Any, ...]], None] | None = None) -> list[Any]:
    """``[fn(registry, *task) for task in tasks]``, in ``workers`` processes when that is more
    than one and there is more than one task (``fn`` a module-level function, tasks picklable).
    ``on_done(task)`` is called as each task finishes (progress); results keep the tasks' order."""
    if workers <= 1 or len(tasks) <= 1:
        out = []
        for task in tasks:
            out.append(fn(registry, *task))
            if on_done is not None:
                on_done(task)
        return out
    pool = ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=multiprocessing.get_context("spawn"))
    try:
        futures = [pool.submit(_call, fn, task) for task in tasks]
        out = []
        for task, fut in zip(tasks, futures):
            out.append(fut.result())
            if on_done is not None:
                on_done(task)
        return out
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def merge_results(parts: list[dict[str, Any]]) -> dict[str, Any]:
    """One :func:`landing.evaluation.evaluate` result from per-cell results, in their order (the
    order the serial loop writes: scenario by scenario, level by level)."""
    out: dict[str, Any] = {"success_rate": {}, "metrics": {}, "trials": parts[0]["trials"], "scenarios": {}}
    randomization: dict[str, Any] = {}
    for part in parts:
        for key in ("success_rate", "metrics"):
            for name, levels in part[key].items():
                out[key].setdefault(name, {}).update(levels)
        out["scenarios"].update(part["scenarios"])
        for name, levels in part.get("randomization", {}).items():
            randomization.setdefault(name, {}).update(levels)
    if randomization:
        out["randomization"] = randomization
    for key, value in parts[0].items():  # e.g. conditions: the same for every cell
        out.setdefault(key, value)
    return out
