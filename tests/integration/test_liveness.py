"""Live coordination over real processes (issue 14): four robots crossing at 1x for 90 s of
simulated time, distributed (`ltl-fleet run`: a router, the simulator, the recorder and one
agent process per robot).

No robot stops for want of a fresh pose when no dropouts are configured (an agent's clock
lags the stamps of the poses it holds by up to one simulator step plus the transport: the
freshness rule tolerates `protocol.clock.CLOCK_SKEW`; before it, four robots stopped over a
hundred times a minute); no robot is held for more than 3 s with nobody in reach; no
collision; every robot reaches a goal; and the summary says what the run achieved
(real-time factor, late ticks, stops by reason). 90 s, not 60: a trip takes about 20 s alone
and the crossing runs at half that pace distributed (README, issue 14), so in 60 s the last
robot's first goal was a coin toss on where the encounters fall (one run in three with a
core kept busy: ``east`` danced 25 s in the junction and reached none).
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from tests.harness import ltl_fleet_command

pytestmark = [pytest.mark.process, pytest.mark.slow]

STALL = 3.0


def test_four_robots_at_1x_keep_moving(tmp_path: Path) -> None:
    out = tmp_path / "run"
    done = subprocess.run(
        [
            *ltl_fleet_command(), "run", "encounters/crossing", "--speed", "1",
            "--duration", "90", "--out", str(out), "--quiet",
        ],
        capture_output=True, text=True, timeout=240,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["collisions"] == 0
    for rid, r in summary["robots"].items():
        assert not any(k.startswith("stop: no fresh pose") for k in r["stops"]), (rid, r)
        assert r["longest_stall_s"] <= STALL, (rid, r)
        assert r["violations"] == 0 and r["goal_entries"] >= 1, (rid, r)
    timing = summary["timing"]
    assert timing["speed"] == 1.0 and timing["ticks"] >= 4 * 10 * 80  # 4 robots, 10 Hz
    assert timing["real_time_factor"] is not None and timing["late_ticks"] <= timing["ticks"]
    assert "timing: asked x1" in done.stdout
