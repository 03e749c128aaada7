"""The README's quick start: exactly two set-up commands, and CI runs the second."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _quick_start() -> dict[str, str]:
    text = (ROOT / "README.md").read_text()
    found = re.findall(r"<!-- quick-start: (\w+) -->\n```bash\n(.+)\n```", text)
    return dict(found)


def test_exactly_two_quick_start_commands() -> None:
    commands = _quick_start()
    assert set(commands) == {"run", "tests"}
    assert "pip install ." in commands["run"] and "ltl-fleet run" in commands["run"]
    assert "pip install '.[dev]'" in commands["tests"] and "pytest" in commands["tests"]


def test_ci_runs_the_readme_test_command() -> None:
    extracted = subprocess.run(
        ["awk", "/<!-- quick-start: tests -->/{getline; getline; print; exit}", "README.md"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert extracted == _quick_start()["tests"]
    assert "quick-start: tests" in (ROOT / ".ci" / "run").read_text()
