"""Evaluation: batched progress of whole episodes, VOC and judgment metrics, reports, the semantic trap."""
