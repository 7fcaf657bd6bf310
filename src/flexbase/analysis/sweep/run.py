"""Running a sweep: every case not yet stored, each once across every process filling the folder, then the table,
summary and maps."""

from __future__ import annotations

from pathlib import Path

from ..._jit import source_hash
from ...loop.scenario import scenario_from_dict
from ...loop.simulate import simulate
from ...progress import Progress
from ...results.io import is_summary
from ...results.store import RecordStore, atomic, prepare_dir, write_json
from ..execute import check_workers, run_stored
from .file import Sweep
from .maps import map_figures
from .plan import plan, reachable
from .table import shares, table


def run_case(case: dict) -> dict:
    """Simulate one case (no plots, no time series), on a local worker or a Dask worker.

    Returns
    -------
    dict
        The record (:class:`flexbase.results.store.RecordStore`): ``case_id``, ``summary`` (SPEC section 5, or
        None), ``error`` (None, or the one-line error of a case that raised) and ``source``
        (:func:`flexbase._jit.source_hash` of the code that ran it).
    """
    record = {"case_id": case["case_id"], "summary": None, "error": None, "source": source_hash()}
    try:
        scenario = scenario_from_dict(
            case["layout"], case["name"], Path(case["relative_to"]) if case["relative_to"] else None
        )
        record["summary"] = simulate(scenario).summary()
    except Exception as exc:  # recorded with the case; the sweep goes on
        record["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
    return record


def run_sweep(sweep: Sweep, out, workers: int | None = None, scheduler: str | None = None, progress: bool = True,
              plots: bool = True, *, run=run_case) -> dict:
    """Run every case not yet stored under ``out``, then write the table, summary and maps.

    Parameters
    ----------
    sweep : Sweep
    out : str or Path
        Output folder; ``out/cases`` holds one record per finished case
        (:class:`flexbase.results.store.RecordStore`).
    workers : int, optional
        Local worker processes (default: all cores).
    scheduler : str, optional
        ``dask.distributed`` scheduler address; the cases run on that cluster.
    progress : bool
        Write a progress line (cases done, failed, estimated time left) to stderr.
    plots : bool
        Write ``success.png`` and ``peak_deflection.png``.
    run : callable
        ``run(case) -> record`` for one case, a module-level (picklable) function: :func:`run_case`, or one that
        makes the same kind of record another way.

    Returns
    -------
    dict
        What ``summary.json`` holds: counts and the success shares.
    """
    check_workers(workers)
    root = prepare_dir(out)
    here = source_hash()
    store = RecordStore(root / "cases", here, is_summary)
    inside = reachable(sweep)
    cases = plan(sweep, inside)
    records, kinds = store.scan(cases)
    done = {k for k, r in records.items() if r["error"] is None}
    todo = {k: c for k, c in cases.items() if k not in done}
    bar = Progress(f"sweep {sweep.name}", len(todo)) if progress and todo else None
    by_another = run_stored(run, store, todo, records, workers, scheduler,
                            on_record=lambda r: bar and bar.update(r["error"] is not None))
    frame = table(cases, records, sweep.criteria)
    for name, write in (("table.parquet", frame.to_parquet), ("table.csv", frame.to_csv)):
        with atomic(root / name) as tmp:
            write(tmp, index=False)
    share_list = shares(sweep, frame, inside)
    totals = {}
    for s in share_list:
        t = totals.setdefault(s["controller"], [0, 0])
        t[0] += s["succeeded"]
        t[1] += s["reachable_start_points"]
    summary = {
        "sweep": sweep.name,
        "robot": sweep.robot,
        "controllers": list(sweep.controllers),
        "start_points": len(sweep.points),
        "cases": len(cases),
        "run_now": len(todo) - by_another,
        "run_by_another_process": by_another,
        "skipped_already_stored": len(done),
        "rerun_stored_by_other_source": kinds["other-source"],
        "rerun_unreadable": kinds["unreadable"],
        "source": here,
        "errors": int((frame.error != "").sum()),
        "criteria": {"completed": True, **sweep.criteria},
        "share_by_controller": {c: ok / n for c, (ok, n) in totals.items()},
        "shares": share_list,
    }
    write_json(root / "summary.json", summary)
    if plots:
        map_figures(sweep, frame, inside, share_list, root)
    return summary
