"""The corpus stages (ingest, keyframes, sample, pairs, frames: each a Stage subclass), datagen, stats, exports."""
