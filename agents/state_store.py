"""Where an agent keeps what it must not forget across a restart: its tracked Büchi states.

One small JSON file per robot under ``--state-dir``, replaced atomically (written to a
temporary file in the same directory, flushed to disk, then renamed over the old one), so a
crash at any instant leaves either the previous state or the new one, never half a file.
The agent writes it whenever its belief or its cycle count changes and reads it at start:
restarted with the same command, it resumes its task from the region it is in and the Büchi
states it had reached, not from the task's beginning.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
from pathlib import Path
from typing import Any

from protocol.keys import validate_chunk

__all__ = ["StateStore"]

log = logging.getLogger("ltl-fleet.agent")


class StateStore:
    """The state file of one robot of one scenario."""

    def __init__(self, directory: str | Path, scenario_name: str, robot_id: str) -> None:
        self.directory = Path(directory)
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in scenario_name)
        self.path = self.directory / f"{safe}--{validate_chunk(robot_id, 'robot id')}.json"

    def load(self) -> dict[str, Any] | None:
        """The saved snapshot, or None (none yet, or unreadable: logged, then ignored)."""
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        except OSError as exc:
            log.warning("cannot read %s (%s); starting the task afresh", self.path, exc)
            return None
        try:
            data = json.loads(text)
        except ValueError:
            log.warning("%s is not valid JSON; starting the task afresh", self.path)
            return None
        return data if isinstance(data, dict) else None

    def save(self, snapshot: dict[str, Any]) -> None:
        """Replace the saved snapshot atomically."""
        self.directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=self.path.name, suffix=".tmp", dir=self.directory)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump(snapshot, f)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
