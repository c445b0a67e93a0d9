"""Keyframe proposals, the annotation store and review in Rerun (issue: annotation)."""
