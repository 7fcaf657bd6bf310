"""A cheap stand-in for a sweep case's simulation, for the tests of the sweep's orchestration (storing, locking,
resuming, sharing a folder, Dask): no physics, no compiled code, so a worker process starts in a second.

``fake_case(case)`` makes the record ``run_case`` would make, with a summary of every key and kind of
:data:`flexbase.loop.metrics.SUMMARY_KINDS`, its numbers drawn from the case's id: the same case gives the same
record wherever and however often it runs, and different cases differ (some meet the tiny sweep's criteria, some
do not).  Two environment variables (read in the worker, inherited from the test) shape its timing:
``SWEEP_CASES_SECONDS`` makes each case take that long; ``SWEEP_CASES_BARRIER`` (a folder) makes each case wait, up
to 60 s, until ``SWEEP_CASES_PARTIES`` (default 2) different processes have started a case (a sweep whose worker
started a case has read the folder: so two sweeps are known to overlap).  ``RAN`` lists the ids of the cases run in
this process (Dask workers that are threads of the test).
"""

import hashlib
import os
import time

from flexbase._jit import source_hash
from flexbase.loop.metrics import SUMMARY_KINDS

#: Case ids run in this process, in order.
RAN: list[str] = []
#: Called before each case when set (a test whose Dask workers are threads of its own process sets it).
WAIT = None


def _value(case_id: str, key: str) -> float:
    """A number in [0, 2e-3) drawn from the case id and the key."""
    digest = hashlib.sha1(f"{case_id}/{key}".encode()).digest()
    return 2e-3 * int.from_bytes(digest[:6], "big") / 2**48


def fake_summary(case: dict) -> dict:
    """A summary of every SPEC section 5 key for ``case``, its numbers from :func:`_value`."""
    made = {"string": lambda key: f"fake {key}", "bool": lambda key: True,
            "number": lambda key: _value(case["case_id"], key), "number or null": lambda key: None,
            "numbers": lambda key: [], "intervals": lambda key: [], "named numbers": lambda key: {},
            "numbers or nulls": lambda key: [], "tables of named numbers": lambda key: {},
            "object or null": lambda key: None}
    summary = {key: made[kind](key) for key, kind in SUMMARY_KINDS.items()}
    summary.update(controller=case["controller"], status="ok", message="")
    return summary


def _barrier() -> None:
    folder = os.environ.get("SWEEP_CASES_BARRIER")
    if not folder:
        return
    open(os.path.join(folder, str(os.getpid())), "w").close()
    parties, deadline = int(os.environ.get("SWEEP_CASES_PARTIES", "2")), time.time() + 60
    while len(os.listdir(folder)) < parties and time.time() < deadline:
        time.sleep(0.02)


def fake_case(case: dict) -> dict:
    """The record of ``case`` (module docstring)."""
    _barrier()
    if WAIT is not None:
        WAIT()
    time.sleep(float(os.environ.get("SWEEP_CASES_SECONDS", "0")))
    RAN.append(case["case_id"])
    return {"case_id": case["case_id"], "summary": fake_summary(case), "error": None, "source": source_hash()}
