"""Generating episodes with known outcomes and sub-task boundaries (simulators)."""
