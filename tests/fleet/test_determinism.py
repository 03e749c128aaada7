"""Determinism across processes: two lockstep runs of the same scenario in two processes with
different hash seeds (``PYTHONHASHSEED``: the iteration order of every set and frozenset of
region names, robot ids and Büchi-state labels) write the same summary and, byte for byte,
the same recording. Runs with conflicts, re-plans and a deadlock, in both coordination
modes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import scenarios
from fleet.recording import read_recording
from tests.harness import ltl_fleet_command

pytestmark = pytest.mark.process

HASH_SEEDS = ("1", "4242")
SHIPPED = Path(scenarios.__file__).parent


def _env(hash_seed: str) -> dict[str, str]:
    return {**os.environ, "PYTHONHASHSEED": hash_seed}


def test_the_two_hash_seeds_order_sets_of_region_names_differently() -> None:
    """Else the runs below would prove nothing."""
    code = "print(list(frozenset(f'R{i}' for i in range(1, 50))))"
    orders = {
        subprocess.run(
            [sys.executable, "-c", code], env=_env(s), capture_output=True, text=True, timeout=30
        ).stdout
        for s in HASH_SEEDS
    }
    assert len(orders) == 2


WALLS = """
import numpy as np
from protocol.scenario import load_scenario
from sim.humans import SocialForceWalker
ws = load_scenario("{scenario}").workspace
rng = np.random.default_rng(0)
for x, y in rng.uniform(-3.2, 3.2, (2000, 2)):
    print(SocialForceWalker(ws, 0.25, 0.5, ((0.0, 0.0),), (x, y))._walls())
"""


def test_a_walker_is_pushed_off_the_walls_alike_in_every_process() -> None:
    """The social-force push of the blocked regions (a set) on people at 2000 points of
    the crossing, to the last bit: a sum in the set's order differs between hash seeds."""
    code = WALLS.format(scenario=SHIPPED / "encounters" / "crossing.yaml")
    forces = [
        subprocess.run(
            [sys.executable, "-c", code], env=_env(s), capture_output=True, text=True, timeout=60
        )
        for s in HASH_SEEDS
    ]
    assert all(f.returncode == 0 for f in forces), forces[0].stderr
    assert forces[0].stdout.count("\n") == 2000
    assert forces[0].stdout == forces[1].stdout


@pytest.mark.parametrize(
    ("scenario", "duration"),
    [
        (SHIPPED / "encounters" / "swap4.yaml", 20),  # priority: broadcasts, waits, a deadlock
        # comm-free: local MPC, a person; 35 s, as robots that pass each other clear drive
        # on (`replan.drive_on`): 2 re-plans in the first 20 s, 5 in 35
        (SHIPPED / "exp1_commfree_human.yaml", 35),
    ],
    ids=["swap4", "exp1_commfree_human"],
)
def test_lockstep_runs_with_different_hash_seeds_are_identical(
    tmp_path: Path, scenario: Path, duration: int
) -> None:
    runs: dict[str, tuple[Path, subprocess.Popen]] = {}
    try:
        for seed in HASH_SEEDS:  # both at once: two processes, two cores
            out = tmp_path / f"hash{seed}"
            argv = [*ltl_fleet_command(), "run", str(scenario), "--lockstep"]
            argv += ["--duration", str(duration), "--out", str(out), "--quiet"]
            runs[seed] = (out, subprocess.Popen(argv, env=_env(seed), stderr=subprocess.PIPE))
        for _, proc in runs.values():
            _, err = proc.communicate(timeout=300)
            assert proc.returncode == 0, err.decode()
    finally:  # every process stopped, even when one failed
        for _, proc in runs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    (a, _), (b, _) = runs.values()
    sa = json.loads((a / "summary.json").read_text())
    sb = json.loads((b / "summary.json").read_text())
    assert sum(r["conflicts"] for r in sa["robots"].values()) >= 3  # a run worth comparing
    assert sum(r["replans"] for r in sa["robots"].values()) >= 3
    assert sa == sb
    ra, rb = read_recording(a / "run.mcap"), read_recording(b / "run.mcap")
    assert len(ra.samples) == len(rb.samples)
    for x, y in zip(ra.samples, rb.samples, strict=True):  # the first difference, readable
        assert (x.key, x.t, x.payload) == (y.key, y.t, y.payload), (x.message, y.message)
    assert (a / "run.mcap").read_bytes() == (b / "run.mcap").read_bytes()
