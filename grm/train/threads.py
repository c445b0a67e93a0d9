"""Thread counts from the cores this process may actually use, so training does not oversubscribe a busy machine.

Torch's intra-op pool defaults to every core of the machine and, under OpenMP, its
threads spin while they wait for each other: next to another process doing the same,
or next to DataLoader workers, most of the time goes to threads waiting on
descheduled threads. grm gives each loader worker one thread (torch and OpenCV) and
the training process the remaining cores of its affinity mask (at least one).
"""

from __future__ import annotations

import os


def available_cores() -> int:
    """Cores this process may run on (its affinity mask: a container's or taskset's limit), not the machine's."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def training_threads(requested: int, workers: int) -> int:
    """Torch threads of the training process: `requested`, else OMP_NUM_THREADS when set, else its share of the
    cores (processes of one launch on this machine share them, LOCAL_WORLD_SIZE) less one per loader worker."""
    if requested > 0:
        return requested
    if os.environ.get("OMP_NUM_THREADS", "").isdigit():
        return max(1, int(os.environ["OMP_NUM_THREADS"]))
    processes = int(os.environ.get("LOCAL_WORLD_SIZE", "1") or 1)
    return max(1, available_cores() // max(1, processes) - workers)


def one_thread_worker(_worker: int) -> None:
    """DataLoader worker_init_fn: one torch and one OpenCV thread per loader worker."""
    import cv2
    import torch

    torch.set_num_threads(1)
    cv2.setNumThreads(1)
