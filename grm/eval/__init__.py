"""Progress prediction, VOC and judgment metrics, reports and the RL reward (issue: evaluation)."""
