"""Human in the loop: joystick node (evdev, keyboard, script) and the mixed-initiative law.

Thesis 5.3 (mixed-initiative controller) and 6.5 (experiment 3). Pure modules, tested
directly; only `hil.node` touches devices, the terminal, the clock and the bus:

* `hil.mixing`: the law ``u = u_r + kappa u_h`` with ``kappa = min(kappa_o, kappa_t)`` (or
  the thesis' G_mix blend) from the gaps to obstacles and to trap regions; the agent core
  calls `MixedInitiative.step` once per control tick (see the module docstring).
* `hil.teleop`: operator input samples -> `protocol.messages.Teleop` messages (sequence
  numbers, deadman, release burst).
* `hil.gamepad`: evdev events -> body-frame velocities (axes, dead zone, deadman button),
  device listing and error texts.
* `hil.keyboard`: keys -> body-frame velocities (w/a/s/d, q/e, space toggles the deadman).
* `hil.script`: timed teleop scripts (``t vx vy w`` lines) for demos, tests and the
  scripted operators of ``scenarios/teleop/``.
* `hil.node`: ``ltl-fleet joystick --robot ID --scenario S``.
* `hil.errors`: the package's typed errors (`protocol.errors.FleetError` subclasses).

Imports only `protocol` (ARCHITECTURE.md).
"""
