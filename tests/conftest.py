"""Fixtures shared by every test directory."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
from hypothesis import settings

from tests.harness import ProcessGroup, free_port, ltl_fleet_command

# Property tests draw the same examples on every run (a landing is never decided by a new
# random draw); `HYPOTHESIS_PROFILE=explore pytest ...` searches afresh, as a dev session may.
settings.register_profile("repeatable", derandomize=True, database=None)
settings.register_profile("explore", max_examples=2000)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    """Remember each phase's report on the item, so fixtures know whether the test failed."""
    report = yield
    item.stash.setdefault(_FAILED, False)
    if report.failed:
        item.stash[_FAILED] = True
    return report


_FAILED = pytest.StashKey[bool]()


@pytest.fixture
def procs(request: pytest.FixtureRequest) -> Iterator[ProcessGroup]:
    """A process group stopped at the end of the test, whatever happened; its processes'
    logs are kept (and their directory printed) when the test failed."""
    group = ProcessGroup()
    try:
        yield group
    finally:
        group.finish(keep_logs=request.node.stash.get(_FAILED, True))


@pytest.fixture
def router(procs: ProcessGroup) -> str:
    """A real Zenoh router (`ltl-fleet router`) on a free loopback port; its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs.start("router", [*ltl_fleet_command(), "router", "--listen", endpoint])
    assert procs.wait_for_output("router", "router listening on", 20.0), procs.describe()
    return endpoint
