"""Test-wide settings: localhost-only ROS 2 discovery, a unique domain per test process, a log dir; and the
test levels, one folder each: ``unit/`` (plain code in this process), ``integration/`` (processes and
bags), ``system/`` (whole ROS systems). Each test gets its folder's marker (``-m unit`` runs that level),
and a test in ``unit/`` that starts processes (the ``ros`` marker) is a collection error. The ``study``
tests run only when a ``-m`` expression names them.

A test process's domains lie in its own band of ``support.DOMAIN_BAND`` ids: pytest-xdist worker ``gwN``
(``./test.sh`` runs two) in band ``N % 2``, a serial run in band 0. Inside the band the process's own
domain is shifted by its PID, so two test runs on one machine rarely meet either.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from slip_msgs_py.discovery import use_discovery_profile

from support import DOMAIN_BAND

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
_worker = os.environ.get("PYTEST_XDIST_WORKER")
if _worker is not None:  # a worker: its own band (it inherited the controller's environment)
    _band = (int(_worker[2:]) if _worker[2:].isdigit() else 0) % 2
    os.environ["ROS_DOMAIN_ID"] = str(_band * DOMAIN_BAND + 10 + os.getpid() % 90)
else:
    os.environ.setdefault("ROS_DOMAIN_ID", str(10 + os.getpid() % 90))
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="slip_ros_log_"))
use_discovery_profile()  # the test process's own participants find the system's as fast as they find each other


# ------------------------------------------------------------------ tests that need the machine alone
# A test marked ``alone`` (real-time mode: it keeps the wall clock) runs while the other worker waits:
# every test holds a shared lock on one file of this run, an ``alone`` test an exclusive one; a second
# lock (the turnstile) is taken on the way in, so a waiting ``alone`` test is not starved.
_RUN = os.environ.get("PYTEST_XDIST_TESTRUNUID")
_LOCKS = Path(tempfile.gettempdir()) / f"slip_biped_tests_{_RUN}" if _RUN else None


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None) -> Iterator[None]:
    """Around each test's set-up (its module's fixtures included), call and tear-down."""
    if _LOCKS is None:  # not parallel: nothing to share
        yield
        return
    _LOCKS.mkdir(exist_ok=True)
    alone = item.get_closest_marker("alone") is not None
    with (_LOCKS / "turnstile").open("a") as turnstile, (_LOCKS / "machine").open("a") as machine:
        fcntl.flock(turnstile, fcntl.LOCK_EX)
        try:
            fcntl.flock(machine, fcntl.LOCK_EX if alone else fcntl.LOCK_SH)
        finally:
            if not alone:
                fcntl.flock(turnstile, fcntl.LOCK_UN)
        try:
            yield
        finally:
            fcntl.flock(machine, fcntl.LOCK_UN)
            if alone:
                fcntl.flock(turnstile, fcntl.LOCK_UN)


# ------------------------------------------------------------------ test levels, by folder
LEVELS = ("unit", "integration", "system")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Each test gets the marker of its level's folder; a unit test must not start processes."""
    misfiled = []
    for item in items:
        level = next((part for part in item.path.relative_to(Path(__file__).parent).parts if part in LEVELS), None)
        if level is None:
            misfiled.append(f"{item.nodeid}: not in a level's folder ({', '.join(LEVELS)})")
            continue
        item.add_marker(getattr(pytest.mark, level))
        if level == "unit" and item.get_closest_marker("ros") is not None:
            misfiled.append(f"{item.nodeid}: starts processes (marked ros) but lives in unit/")
    if misfiled:
        raise pytest.UsageError("tests outside their level:\n  " + "\n  ".join(misfiled))
    # the study-sized checks run only when a -m expression names them (./test.sh -m study), whatever else it
    # selects: -m unit is the unit level without them (as an addopts "-m 'not study'" would not be, since a
    # -m of one's own replaces it)
    if "study" not in (config.option.markexpr or ""):
        studies = [item for item in items if item.get_closest_marker("study") is not None]
        if studies:
            config.hook.pytest_deselected(items=studies)
            items[:] = [item for item in items if item.get_closest_marker("study") is None]
