"""One robot's brain: planning, control, re-planning; `core` is the pure control tick and
`node` the Zenoh process around it."""
