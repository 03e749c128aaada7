"""Foxglove (and Lichtblick) views of a run, as JSON with JSON Schemas (pure functions).

`FoxgloveViews` turns bus samples into these channels; the recorder writes them next to the
raw bus messages (so a recording opens in Foxglove with a 2-D scene and plots) and the live
view (`viewer`) serves the very same channels over the Foxglove WebSocket protocol, so one
layout (``fleet/foxglove_layout.json``) serves live runs and replays:

* ``/scene`` (``foxglove.SceneUpdate``): regions (blocked dark grey, regions a task forbids
  red, task goals tinted, the rest light), robots as cylinders of their radius with a heading
  arrow and a sensing-radius ring, people as cylinders, each robot's committed (predicted)
  trajectory as a line, and a red line from a robot to each body it is in conflict with;
* ``/log`` (``foxglove.Log``): every event and e-stop as a log line (collisions, faults and
  an engaged e-stop as errors);
* ``/plot/<robot>/cmd_vel``, ``/plot/<robot>/teleop`` (``ltl_fleet.Twist``): commands;
* ``/plot/<robot>/state`` (``ltl_fleet.RobotState``): pose, region, mode, priority.

All geometry is in the ``world`` frame (metres), z up.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from typing import Any

from fleet.provenance import Provenance
from protocol import keys
from protocol.messages import EStop, Event, Message, Pose, RobotState, Teleop, Twist
from protocol.scenario import Scenario

__all__ = [
    "LOG_SCHEMA",
    "ROBOT_STATE_SCHEMA",
    "SCENE_PERIOD",
    "SCENE_UPDATE_SCHEMA",
    "TWIST_SCHEMA",
    "WORKSPACE_PERIOD",
    "FoxgloveViews",
    "View",
    "estop_log_entry",
    "forbidden_regions",
    "foxglove_topics",
    "goal_colours",
    "log_entry",
    "robot_state_plot",
    "scene_update",
    "task_forbidden",
    "task_goals",
    "to_ns",
    "twist_plot",
    "workspace_entity",
]

FRAME = "world"

SCENE_PERIOD = 0.1
"""[s] of the deriving clock between two ``/scene`` updates."""

WORKSPACE_PERIOD = 5.0
"""[s] the static workspace is repeated this often in ``/scene``, so a viewer that joins a
live run late, or seeks in a recording, still gets the map."""

# -- JSON Schemas (the subset of Foxglove's schemas this module emits) ----------------------

_NUM = {"type": "number"}
_VEC3 = {
    "type": "object",
    "properties": {"x": _NUM, "y": _NUM, "z": _NUM},
    "required": ["x", "y", "z"],
}
_QUAT = {
    "type": "object",
    "properties": {"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM},
    "required": ["x", "y", "z", "w"],
}
_COLOR = {
    "type": "object",
    "properties": {"r": _NUM, "g": _NUM, "b": _NUM, "a": _NUM},
    "required": ["r", "g", "b", "a"],
}
_POSE = {
    "type": "object",
    "properties": {"position": _VEC3, "orientation": _QUAT},
    "required": ["position", "orientation"],
}
_TIME = {
    "type": "object",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0},
    },
}


def _array(item: dict) -> dict:
    return {"type": "array", "items": item}


_CUBE = {"type": "object", "properties": {"pose": _POSE, "size": _VEC3, "color": _COLOR}}
_CYLINDER = {
    "type": "object",
    "properties": {
        "pose": _POSE,
        "size": _VEC3,
        "bottom_scale": _NUM,
        "top_scale": _NUM,
        "color": _COLOR,
    },
}
_ARROW = {
    "type": "object",
    "properties": {
        "pose": _POSE,
        "shaft_length": _NUM,
        "shaft_diameter": _NUM,
        "head_length": _NUM,
        "head_diameter": _NUM,
        "color": _COLOR,
    },
}
_LINE = {
    "type": "object",
    "properties": {
        "type": {"type": "integer"},
        "pose": _POSE,
        "thickness": _NUM,
        "scale_invariant": {"type": "boolean"},
        "points": _array(_VEC3),
        "color": _COLOR,
        "colors": _array(_COLOR),
        "indices": _array({"type": "integer"}),
    },
}
_TEXT = {
    "type": "object",
    "properties": {
        "pose": _POSE,
        "billboard": {"type": "boolean"},
        "font_size": _NUM,
        "scale_invariant": {"type": "boolean"},
        "color": _COLOR,
        "text": {"type": "string"},
    },
}
_ENTITY = {
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "frame_id": {"type": "string"},
        "id": {"type": "string"},
        "lifetime": _TIME,
        "frame_locked": {"type": "boolean"},
        "metadata": _array(
            {
                "type": "object",
                "properties": {"key": {"type": "string"}, "value": {"type": "string"}},
            }
        ),
        "arrows": _array(_ARROW),
        "cubes": _array(_CUBE),
        "spheres": _array(_CUBE),
        "cylinders": _array(_CYLINDER),
        "lines": _array(_LINE),
        "triangles": _array({"type": "object"}),
        "texts": _array(_TEXT),
        "models": _array({"type": "object"}),
    },
}
SCENE_UPDATE_SCHEMA = {
    "title": "foxglove.SceneUpdate",
    "type": "object",
    "properties": {
        "deletions": _array(
            {
                "type": "object",
                "properties": {
                    "timestamp": _TIME,
                    "type": {"type": "integer"},
                    "id": {"type": "string"},
                },
            }
        ),
        "entities": _array(_ENTITY),
    },
}
LOG_SCHEMA = {
    "title": "foxglove.Log",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "level": {"type": "integer", "description": "1 debug, 2 info, 3 warning, 4 error, 5 fatal"},
        "message": {"type": "string"},
        "name": {"type": "string"},
        "file": {"type": "string"},
        "line": {"type": "integer"},
    },
}
TWIST_SCHEMA = {
    "title": "ltl_fleet.Twist",
    "description": "A velocity command or teleop input in the robot's body frame",
    "type": "object",
    "properties": {
        "t": {"type": "number", "description": "clock time [s]"},
        "vx": {"type": "number", "description": "[m/s], body x (forward)"},
        "vy": {"type": "number", "description": "[m/s], body y (left)"},
        "w": {"type": "number", "description": "[rad/s], counter-clockwise"},
        "speed": {"type": "number", "description": "hypot(vx, vy) [m/s]"},
        "source": {"type": "string", "description": "auto, human, mixed, stop, or teleop"},
    },
}
ROBOT_STATE_SCHEMA = {
    "title": "ltl_fleet.RobotState",
    "type": "object",
    "properties": {
        "t": {"type": "number"},
        "x": {"type": "number", "description": "[m] world"},
        "y": {"type": "number", "description": "[m] world"},
        "yaw": {"type": "number", "description": "[rad] world"},
        "region": {"type": "string"},
        "mode": {"type": "string"},
        "priority": {"type": "integer"},
    },
}

# -- builders ------------------------------------------------------------------------------


def _time(t: float) -> dict[str, int]:
    t = max(t, 0.0)
    sec = math.floor(t)
    return {"sec": int(sec), "nsec": min(round((t - sec) * 1e9), 999_999_999)}


def _rgba(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _pose(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> dict[str, Any]:
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
    }


_PALETTE = [
    (0.12, 0.47, 0.71),
    (1.0, 0.50, 0.05),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.40, 0.74),
    (0.55, 0.34, 0.29),
    (0.89, 0.47, 0.76),
    (0.50, 0.50, 0.50),
]


def robot_color(index: int) -> tuple[float, float, float]:
    """The colour of the ``index``-th robot, shared by the scene and the report's figures."""
    return _PALETTE[index % len(_PALETTE)]


def task_goals(task: str, regions: tuple[str, ...]) -> tuple[str, ...]:
    """Regions a task asks to visit (those under ``[]<>``/``GF``/``<>``/``F``), for display
    only: forbidden regions (``[] !R20``) are not goals."""
    known = set(regions)
    found = re.findall(r"(?:\[\]\s*<>|G\s*F|<>|F)\s*\(?\s*(R\d+)", task)
    return tuple(dict.fromkeys(r for r in found if r in known))


def task_forbidden(task: str, regions: tuple[str, ...]) -> tuple[str, ...]:
    """Regions a task forbids for good (under ``[] !``/``G !``, e.g. ``[] !R20``), for
    display only."""
    known = set(regions)
    found = re.findall(r"(?:\[\]|G)\s*\(?\s*!\s*\(?\s*(R\d+)", task)
    return tuple(dict.fromkeys(r for r in found if r in known))


def goal_colours(scenario: Scenario) -> dict[str, int]:
    """Goal region -> colour index: the robot whose own task names it, else (a team
    task's goal, for anyone) the index after the last robot."""
    ws = scenario.workspace
    goals: dict[str, int] = {}
    for i, robot in enumerate(scenario.robots):
        for g in task_goals(robot.task, ws.regions):
            goals.setdefault(g, i)
    if scenario.team is not None:
        for g in task_goals(scenario.team.task, ws.regions):
            goals.setdefault(g, len(scenario.robots))
    return goals


def forbidden_regions(scenario: Scenario) -> set[str]:
    """Regions some robot's task (or the team's) forbids for good, for display."""
    tasks = [r.task for r in scenario.robots]
    if scenario.team is not None:
        tasks.append(scenario.team.task)
    regions = scenario.workspace.regions
    return {r for task in tasks for r in task_forbidden(task, regions)}


def workspace_entity(scenario: Scenario) -> dict[str, Any]:
    """The static scene: one flat cube per region and its name."""
    ws = scenario.workspace
    goals, forbidden = goal_colours(scenario), forbidden_regions(scenario)
    cubes, texts = [], []
    for name in ws.regions:
        cx, cy = ws.center(name)
        if name in ws.blocked:
            color = _rgba(0.25, 0.25, 0.25, 0.9)
        elif name in forbidden:
            color = _rgba(0.85, 0.15, 0.15, 0.35)
        elif name in goals:
            r, g, b = robot_color(goals[name])
            color = _rgba(r, g, b, 0.25)
        else:
            color = _rgba(0.9, 0.9, 0.9, 0.35)
        size = ws.cell * 0.98
        cubes.append(
            {
                "pose": _pose(cx, cy, -0.01),
                "size": {"x": size, "y": size, "z": 0.01},
                "color": color,
            }
        )
        texts.append(
            {
                "pose": _pose(cx - 0.35 * ws.cell, cy + 0.35 * ws.cell, 0.02),
                "billboard": True,
                "font_size": 14.0,
                "scale_invariant": True,
                "color": _rgba(0.2, 0.2, 0.2, 1.0),
                "text": name,
            }
        )
    return {
        "timestamp": _time(0.0),
        "frame_id": FRAME,
        "id": "workspace",
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [
            {"key": "scenario", "value": scenario.name},
            {"key": "forbidden", "value": " ".join(sorted(forbidden, key=ws.index))},
        ],
        "cubes": cubes,
        "texts": texts,
    }


@functools.lru_cache(maxsize=16)
def _ring(radius: float) -> list[dict[str, float]]:
    """The sensing circle of ``radius`` [m] around a robot, in the robot's frame (its line
    is posed at the robot): one list shared by every scene, to the millimetre (a scene of 50
    robots is sent ten times a second)."""
    return [
        {"x": round(radius * math.cos(a), 3), "y": round(radius * math.sin(a), 3), "z": 0.01}
        for a in (2 * math.pi * k / 36 for k in range(37))
    ]


def scene_update(
    t: float,
    scenario: Scenario,
    poses: dict[str, tuple[float, float, float]],
    states: dict[str, RobotState],
    include_workspace: bool = False,
    conflicts: dict[str, set[str]] | None = None,
) -> dict[str, Any]:
    """A scene at time ``t`` [s]: bodies at their latest ``poses`` (x, y, yaw), each
    robot's committed trajectory from its latest state, and a line from each robot to every
    body of ``conflicts[robot]`` (those it is in conflict with) whose pose is known."""
    entities = [workspace_entity(scenario)] if include_workspace else []
    for i, robot in enumerate(scenario.robots):
        pose = poses.get(robot.id)
        if pose is None:
            continue
        x, y, yaw = pose
        r, g, b = robot_color(i)
        p = robot.params
        lines = [
            {
                "type": 0,
                "pose": _pose(x, y),
                "thickness": 1.5,
                "scale_invariant": True,
                "points": _ring(p.sensing_radius),
                "color": _rgba(r, g, b, 0.5),
                "colors": [],
                "indices": [],
            }
        ]
        state = states.get(robot.id)
        if state is not None and state.trajectory:
            lines.append(
                {
                    "type": 0,
                    "pose": _pose(0.0, 0.0),
                    "thickness": 3.0,
                    "scale_invariant": True,
                    "points": [
                        {"x": round(px, 3), "y": round(py, 3), "z": 0.02}
                        for _, px, py in state.trajectory
                    ],
                    "color": _rgba(r, g, b, 0.9),
                    "colors": [],
                    "indices": [],
                }
            )
        for other in sorted((conflicts or {}).get(robot.id, ())):
            if other in poses:
                ox, oy, _ = poses[other]
                lines.append(
                    {
                        "type": 0,
                        "pose": _pose(0.0, 0.0),
                        "thickness": 4.0,
                        "scale_invariant": True,
                        "points": [{"x": x, "y": y, "z": 0.3}, {"x": ox, "y": oy, "z": 0.3}],
                        "color": _rgba(0.9, 0.1, 0.1, 0.9),
                        "colors": [],
                        "indices": [],
                    }
                )
        entities.append(
            {
                "timestamp": _time(t),
                "frame_id": FRAME,
                "id": f"robot/{robot.id}",
                "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": False,
                "metadata": [
                    {"key": "region", "value": state.region if state else ""},
                    {"key": "mode", "value": state.mode if state else ""},
                    {
                        "key": "conflicts",
                        "value": " ".join(sorted((conflicts or {}).get(robot.id, ()))),
                    },
                ],
                "cylinders": [
                    {
                        "pose": _pose(x, y, 0.1, yaw),
                        "size": {"x": 2 * p.radius, "y": 2 * p.radius, "z": 0.2},
                        "bottom_scale": 1.0,
                        "top_scale": 1.0,
                        "color": _rgba(r, g, b, 0.85),
                    }
                ],
                "arrows": [
                    {
                        "pose": _pose(x, y, 0.22, yaw),
                        "shaft_length": 0.8 * p.radius,
                        "shaft_diameter": 0.04,
                        "head_length": 0.1,
                        "head_diameter": 0.1,
                        "color": _rgba(1.0, 1.0, 1.0, 1.0),
                    }
                ],
                "lines": lines,
                "texts": [
                    {
                        "pose": _pose(x, y, 0.35),
                        "billboard": True,
                        "font_size": 14.0,
                        "scale_invariant": True,
                        "color": _rgba(0.0, 0.0, 0.0, 1.0),
                        "text": robot.id if state is None else f"{robot.id} {state.mode}",
                    }
                ],
            }
        )
    for h in scenario.humans:
        pose = poses.get(h.id)
        if pose is None:
            continue
        x, y, _ = pose
        entities.append(
            {
                "timestamp": _time(t),
                "frame_id": FRAME,
                "id": f"human/{h.id}",
                "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": False,
                "metadata": [],
                "cylinders": [
                    {
                        "pose": _pose(x, y, 0.85),
                        "size": {"x": 2 * h.radius, "y": 2 * h.radius, "z": 1.7},
                        "bottom_scale": 1.0,
                        "top_scale": 1.0,
                        "color": _rgba(0.95, 0.75, 0.1, 0.8),
                    }
                ],
            }
        )
    return {"deletions": [], "entities": entities}


def twist_plot(msg: Twist | Teleop) -> dict[str, Any]:
    """A command or teleop input as a plot sample."""
    source = msg.source if isinstance(msg, Twist) else ("teleop" if msg.deadman else "released")
    return {
        "t": msg.t,
        "vx": msg.vx,
        "vy": msg.vy,
        "w": msg.w,
        "speed": math.hypot(msg.vx, msg.vy),
        "source": source,
    }


def robot_state_plot(msg: RobotState) -> dict[str, Any]:
    """A robot state as a plot sample."""
    return {
        "t": msg.t,
        "x": msg.x,
        "y": msg.y,
        "yaw": msg.yaw,
        "region": msg.region,
        "mode": msg.mode,
        "priority": msg.priority,
    }


_LEVELS = {"collision": 4, "fault": 4, "deadlock": 3, "replan_failed": 3, "reject": 3, "estop": 3}


def log_entry(key: str, msg: Event) -> dict[str, Any]:
    """An event as a Foxglove log line."""
    detail = " ".join(f"{k}={v}" for k, v in msg.data.items())
    return {
        "timestamp": _time(msg.t),
        "level": _LEVELS.get(msg.kind, 2),
        "message": f"{msg.kind} {detail}".strip(),
        "name": msg.source,
        "file": key,
        "line": 0,
    }


def to_ns(t: float) -> int:
    """A time [s] in whole nanoseconds, clamped at 0 (MCAP and Foxglove times are unsigned);
    rounded, so that ``to_ns(to_ns(t) / 1e9) == to_ns(t)``."""
    return round(max(t, 0.0) * 1e9)


def estop_log_entry(key: str, msg: EStop) -> dict[str, Any]:
    """An e-stop message as a Foxglove log line (an engage is an error, a release a warning)."""
    what = "ENGAGED" if msg.engaged else "released"
    return {
        "timestamp": _time(msg.t),
        "level": 4 if msg.engaged else 3,
        "message": f"e-stop {what} {msg.reason}".strip(),
        "name": msg.source,
        "file": key,
        "line": 0,
    }


def foxglove_topics(scenario: Scenario) -> dict[str, dict[str, Any]]:
    """Every Foxglove topic `FoxgloveViews` can derive for ``scenario`` and its JSON Schema
    (the live view advertises them all at once)."""
    topics = {"/scene": SCENE_UPDATE_SCHEMA, "/log": LOG_SCHEMA}
    for robot in scenario.robots:
        topics[f"/plot/{robot.id}/cmd_vel"] = TWIST_SCHEMA
        topics[f"/plot/{robot.id}/teleop"] = TWIST_SCHEMA
        topics[f"/plot/{robot.id}/state"] = ROBOT_STATE_SCHEMA
    return topics


@dataclass(frozen=True, slots=True)
class View:
    """One derived Foxglove message: its topic and schema, the JSON object, its log time
    (the deriving clock) and publish time (the bus message's own ``t``) [s]."""

    topic: str
    schema: dict[str, Any]
    message: dict[str, Any]
    log_t: float
    publish_t: float


class FoxgloveViews:
    """Bus samples -> the Foxglove channels of a run (module docstring); no I/O.

    `derive` takes every decoded sample in arrival order with the deriving clock's time
    ``t`` [s] (the recorder's clock, the live view's, or a recording's log time) and returns
    the messages to write or serve. ``/scene`` is produced at most every `SCENE_PERIOD` of
    that clock, with the workspace in the first one and every `WORKSPACE_PERIOD` after it
    (or in the next one after `refresh_workspace`)."""

    def __init__(
        self,
        scenario: Scenario,
        scene_period: float = SCENE_PERIOD,
        workspace_period: float = WORKSPACE_PERIOD,
    ) -> None:
        self.scenario = scenario
        self.scene_period = scene_period
        self.workspace_period = workspace_period
        self.provenance = Provenance(scenario)
        """the views show only what the run's own processes published"""
        self.poses: dict[str, tuple[float, float, float]] = {}
        self.states: dict[str, RobotState] = {}
        self.conflicts: dict[str, set[str]] = {}
        # Scheduled in whole nanoseconds, the resolution of MCAP log times, so a recording
        # replayed by its log times yields the very same updates.
        self._next_scene: int | None = None
        self._next_workspace: int | None = None

    def refresh_workspace(self) -> None:
        """Put the workspace into the next ``/scene`` (a new viewer subscribed)."""
        self._next_workspace = None

    def derive(self, key: str, message: Message, t: float) -> list[View]:
        """The Foxglove messages for one bus sample of ``key`` at clock time ``t`` [s]:
        none for a sample the run's own processes did not publish (`fleet.provenance`)."""
        out: list[View] = []
        if not self.provenance.believe(key, message, t):
            return out
        log_t = max(t, 0.0)
        publish_t = max(message.t, 0.0)
        try:
            parsed = keys.parse(key)
        except keys.KeyExprError:
            return out
        ident = parsed.ident
        if isinstance(message, Pose):
            if message.tracked:
                self.poses[message.body] = (message.x, message.y, message.yaw)
        elif isinstance(message, RobotState):
            self.states[message.robot] = message
            out.append(
                View(
                    f"/plot/{ident}/state",
                    ROBOT_STATE_SCHEMA,
                    robot_state_plot(message),
                    log_t,
                    publish_t,
                )
            )
        elif isinstance(message, Twist):
            out.append(
                View(f"/plot/{ident}/cmd_vel", TWIST_SCHEMA, twist_plot(message), log_t, publish_t)
            )
        elif isinstance(message, Teleop):
            out.append(
                View(f"/plot/{ident}/teleop", TWIST_SCHEMA, twist_plot(message), log_t, publish_t)
            )
        elif isinstance(message, Event):
            self._on_event(parsed, message)
            out.append(View("/log", LOG_SCHEMA, log_entry(key, message), log_t, publish_t))
        elif isinstance(message, EStop):
            out.append(View("/log", LOG_SCHEMA, estop_log_entry(key, message), log_t, publish_t))
        t_ns = to_ns(t)
        if (self._next_scene is None or t_ns >= self._next_scene) and self.poses:
            with_workspace = self._next_workspace is None or t_ns >= self._next_workspace
            if with_workspace:
                self._next_workspace = t_ns + to_ns(self.workspace_period)
            self._next_scene = t_ns + to_ns(self.scene_period)
            update = scene_update(
                t, self.scenario, self.poses, self.states, with_workspace, self.conflicts
            )
            out.append(View("/scene", SCENE_UPDATE_SCHEMA, update, log_t, log_t))
        return out

    def _on_event(self, parsed: keys.ParsedKey, event: Event) -> None:
        if parsed.kind != "event" or event.kind not in ("conflict", "conflict_end"):
            return
        other = event.data.get("other", event.data.get("body"))
        if not isinstance(other, str):
            return
        active = self.conflicts.setdefault(parsed.ident, set())
        if event.kind == "conflict":
            active.add(other)
        else:
            active.discard(other)
