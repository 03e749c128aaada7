"""Fixtures shared by every test directory."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.harness import ProcessGroup, free_port, ltl_fleet_command


@pytest.fixture
def procs() -> Iterator[ProcessGroup]:
    """A process group stopped at the end of the test, whatever happened."""
    with ProcessGroup() as group:
        yield group


@pytest.fixture
def router(procs: ProcessGroup) -> str:
    """A real Zenoh router (`ltl-fleet router`) on a free loopback port; its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs.start("router", [*ltl_fleet_command(), "router", "--listen", endpoint])
    assert procs.wait_for_output("router", "router listening on", 20.0), procs.describe()
    return endpoint
