"""Operator tools: the ``ltl-fleet`` CLI, launcher, recorder and report."""
