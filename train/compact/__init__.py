"""The compact GRM: a small multi-view transformer trained from scratch on a CPU."""
