"""Training GRMs: the pair stream, the training loop, run directories, one-shot adaptation (models: grm.models)."""
