"""Pair datasets, the compact and VLM GRMs, and their training loops (issue: training)."""
