"""A sweep's worker entry points: one run, one input's build, and a run's ``runs.csv`` row.

They run in the local process pool's workers or as Ray tasks (:mod:`core.experiments.sweep`
sends them), so they take and return plain JSON-ready values.
"""

from __future__ import annotations

import os
import time
from typing import Any

from core.belief import Belief
from core.experiments.config import RunConfig
from core.experiments.inputs import Resolver
from core.experiments.probes import prebuild
from core.experiments.run import cached_upper_bounds, run_experiment, single_threaded_blas


def run_one(config_dict: dict[str, Any], folder: str) -> dict[str, Any]:
    """Worker entry point (process pool or Ray task): one run into ``folder``."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    t0 = time.perf_counter()
    try:
        res = run_experiment(RunConfig.from_dict(config_dict), folder, quiet=True)
    except Exception as exc:  # noqa: BLE001 - one failed run must not stop the sweep
        first = (str(exc).strip().splitlines() or [""])[0]
        return {
            "status": "failed",
            "error": f"{type(exc).__name__}: {first}",
            "seconds": time.perf_counter() - t0,
        }
    return row_from_summary(res.summary, status=res.status, seconds=time.perf_counter() - t0)


def prebuild_one(config_dict: dict[str, Any], bound_modes: tuple[str, ...] = ()) -> str:
    """Worker entry point: build and cache one object's inputs (and decomposition), and
    the upper bounds of every weight mode in ``bound_modes`` (each computed once per
    sweep, not once per run, and never by two workers at once)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    config = RunConfig.from_dict(config_dict)
    with single_threaded_blas():
        inputs = Resolver(config).inputs()
        prebuild(config, inputs)
        for mode in bound_modes:
            cached_upper_bounds(Belief(inputs.hypotheses, mode=mode), inputs.ground_truth)
    return config.object_name


def prebuild_task(task: tuple[dict[str, Any], tuple[str, ...]]) -> str:
    """Pool entry point of :func:`prebuild_one`."""
    return prebuild_one(*task)


def row_from_summary(summary: dict[str, Any], status: str, seconds: float | None) -> dict[str, Any]:
    j = summary["jaccard"]
    ub = summary.get("upper_bounds", {})
    return {
        "status": status,
        "touches": len(j) - 1,
        "jaccard_0": j[0],
        "jaccard_final": j[-1],
        "improvement": j[-1] - j[0],
        "best_single": ub.get("best_single"),
        "oracle_weights": ub.get("oracle_weights"),
        "contacts": summary.get("outcomes", {}).get("contact", 0),
        "repeats": sum(summary["repeats"]) if isinstance(summary.get("repeats"), list) else None,
        "seconds": seconds,
    }


def run_indexed(task: tuple[int, dict[str, Any], str]) -> tuple[int, dict[str, Any]]:
    """Pool entry point: ``(index, config, folder)`` -> ``(index, runs.csv row)``."""
    i, config_dict, folder = task
    return i, run_one(config_dict, folder)
