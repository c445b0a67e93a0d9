"""Keyframe proposals, their review in Rerun and the annotation commands (the store is grm/annotations.py)."""
