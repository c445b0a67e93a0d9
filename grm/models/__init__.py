"""The GRMs: the HopModel interface, what a model sees (PairSample), the compact and the VLM model, load/save."""
