"""Ingest: read LeRobot v3 datasets and raw per-camera video episodes into a corpus."""
