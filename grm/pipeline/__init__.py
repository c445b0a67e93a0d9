"""Data pipeline stages: ingest sources into a corpus (later: keyframes, sampling, pairs, frames)."""
