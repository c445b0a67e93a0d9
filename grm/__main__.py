"""`python -m grm ...` (what `accelerate launch -m grm train vlm ...` runs on every process)."""

from grm.cli import main

main()
