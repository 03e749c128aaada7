"""Which robots of a scenario a person who does not stop for robots can walk into, whatever
the robot does: a person walking straight at a robot is sensed at the edge of the robot's
sensing circle (`protocol.sensing`), and from then on closes at its walking speed; the robot,
one control period later, steps sideways at its top speed. It gets clear when the sideways
step reaches the two radii before the person does. A robot that cannot is *outpaced*: a
collision is then a matter of where the robot happens to stand, not of how it decides (the
communication-free crowd: robots 0.8 m sensing, 0.35 m/s; people 0.5 m/s).

Pure: reads a `Scenario`; distances [m], speeds [m/s], times [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from protocol.scenario import HumanSpec, Scenario

__all__ = ["Outpaced", "outpaced", "walking_speed"]


@dataclass(frozen=True, slots=True)
class Outpaced:
    """Robot ``robot`` cannot step out of the way of person ``human`` in time: it has
    ``warning`` s from sensing the person to contact and gets ``reach`` m of the ``need`` m
    sideways; ``sensing_needed`` is the sensing radius that would do."""

    robot: str
    human: str
    speed: float
    warning: float
    reach: float
    need: float
    sensing_needed: float

    def message(self) -> str:
        return (
            f"robot {self.robot} cannot step out of the way of {self.human} walking straight at "
            f"it at {self.speed:.2f} m/s: {self.warning:.2f} s from sensing to contact, "
            f"{self.reach:.2f} m of the {self.need:.2f} m it needs sideways; a sensing radius of "
            f"{self.sensing_needed:.2f} m would give it the time"
        )


def walking_speed(human: HumanSpec) -> float | None:
    """[m/s] how fast ``human`` walks without yielding to robots: the fastest leg of a
    scripted path, the speed of an oblivious random walk or of a social-force walker that
    does not avoid robots; None for one that yields to robots."""
    if human.path:
        legs = zip(human.path, human.path[1:], strict=False)
        speeds = [
            math.hypot(b[0] - a[0], b[1] - a[1]) / (b[2] - a[2]) for a, b in legs if b[2] > a[2]
        ]
        return max(speeds, default=0.0)
    if human.social_force is not None:
        sf = human.social_force
        return None if sf.avoid_robots else sf.speed
    if human.random_walk is not None:
        rw = human.random_walk
        return None if rw.yields else rw.speed
    return None


def outpaced(scenario: Scenario) -> list[Outpaced]:
    """Every (robot, person) pair where the person, walking straight at the robot, reaches
    it before a sideways step at the robot's top speed, begun one control period after the
    person is first sensed, gets it clear (module docstring)."""
    out = []
    delay = 1.0 / scenario.control.rate
    edge = scenario.replan.sensing == "edge"
    for h in scenario.humans:
        speed = walking_speed(h)
        if not speed:
            continue
        for r in scenario.robots:
            p = r.params
            contact = p.radius + h.radius
            sensed_at = p.sensing_radius + (h.radius if edge else 0.0)
            warning = max((sensed_at - contact) / speed, 0.0)
            reach = p.v_max * max(warning - delay, 0.0)
            if reach >= contact:
                continue
            # sensed_at - contact = speed * (contact / v_max + delay)
            needed = contact + speed * (contact / p.v_max + delay) - (h.radius if edge else 0.0)
            out.append(Outpaced(r.id, h.id, speed, warning, reach, contact, needed))
    return out
