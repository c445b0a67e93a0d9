"""Pairs and frame-store throughput at scale, local vs Ray executor, against the authors' extract-everything way.

    .venv/bin/python -m bench.scale [--quick] [--only pairs|frames [--pairs-from JSON]] [--json PATH]

1. `grm pairs` on 10,000 synthetic episodes x 200 pairs and 100,000 x 20
   (index only, both about 2M pairs): local 1 and 2 workers, Ray 1 and 2 CPUs.
2. `grm frames` on a synthetic raw source (per-camera H.264 mp4 in the
   authors' layout) with the same four executors, against plain PyAV decode +
   JPEG encode of the same frames.
3. The authors' way on the same source: every frame of every camera to its
   own JPEG file (1 and 2 processes), then the pair records as JSON of file
   paths; its time and bytes against `grm pairs` + `grm frames`.
4. The paper's corpus (100K trajectories, 35M pairs, 3,400 h of video) from
   the measured per-core costs: core-hours, and worker cores for a wall time.

`--only pairs` runs 1, `--only frames` runs 2 and 3; the estimate (4) needs
both, so `--only frames --pairs-from JSON` takes the pairs figures of an
earlier run's JSON (without it the estimate is skipped).

Every configuration runs in a fresh subprocess, so its peak memory is its own:
the driver's high-water RSS and the whole process tree's (pool or Ray workers,
raylet, GCS) sampled every 0.2 s, with the tree's CPU time. Ray start-up
(import, init, one warm task per CPU) is timed apart from the stage. Upstream
stages are built beforehand, untimed. The machine may be shared: the load
average is printed at start and end, and core-hours come from CPU time.

Modules: `source` writes the synthetic raw source, `authors` is the authors'
way, `configs` runs one configuration in its own process (measured by
`memory`), `measure` runs each part's configurations into figures, `tables`
prints them, `estimate` scales them to the paper's corpus.
"""
