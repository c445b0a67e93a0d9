"""Peak memory and CPU time of a process and all its descendants, sampled in a thread (psutil, else /proc).

The tree is found by parent pid, recursively, at every sample, so pool workers
and a local Ray instance (gcs_server, raylet, its workers) are counted while
they live. RSS counts shared pages once per process; PSS splits them between
the processes that map them, so a tree's PSS is what it holds of the machine.
"""

from __future__ import annotations

import os
import resource
import threading
from pathlib import Path

try:
    import psutil
except ImportError:  # the /proc reader below does the same on Linux
    psutil = None

PAGE = os.sysconf("SC_PAGE_SIZE")
TICKS = os.sysconf("SC_CLK_TCK")


def _proc_table() -> dict[int, tuple[int, float, int]]:
    """{pid: (ppid, cpu seconds, rss bytes)} of every process /proc shows."""
    table = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:  # gone since the listing
            continue
        fields = stat[stat.rfind(")") + 2 :].split()  # after "pid (comm) ": state ppid ... utime stime ... rss
        table[int(entry.name)] = (int(fields[1]), (int(fields[11]) + int(fields[12])) / TICKS, int(fields[21]) * PAGE)
    return table


def _proc_pss(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            if line.startswith("Pss:"):
                return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def tree_sample(root: int) -> dict[int, tuple[float, int, int | None]]:
    """{pid: (cpu seconds, rss bytes, pss bytes or None)} of `root` and its descendants now."""
    if psutil is not None:
        try:
            top = psutil.Process(root)
            procs = [top, *top.children(recursive=True)]
        except psutil.Error:
            return {}
        out = {}
        for proc in procs:
            try:
                with proc.oneshot():
                    cpu = proc.cpu_times()
                    try:
                        memory = proc.memory_full_info()
                        rss, pss = memory.rss, getattr(memory, "pss", None)
                    except psutil.AccessDenied:
                        rss, pss = proc.memory_info().rss, None
                out[proc.pid] = (cpu.user + cpu.system, rss, pss)
            except psutil.Error:  # exited between the listing and the read
                continue
        return out
    table = _proc_table()
    children: dict[int, list[int]] = {}
    for pid, (ppid, _, _) in table.items():
        children.setdefault(ppid, []).append(pid)
    pids, stack = [], [root]
    while stack:
        pid = stack.pop()
        if pid in table:
            pids.append(pid)
            stack.extend(children.get(pid, []))
    return {pid: (table[pid][1], table[pid][2], _proc_pss(pid)) for pid in pids}


class TreeSampler:
    """`with TreeSampler() as s: ...` then s.peak_rss, s.peak_pss, s.peak_processes, s.cpu_seconds."""

    def __init__(self, root: int | None = None, interval: float = 0.2):
        self.root, self.interval = root or os.getpid(), interval
        self.peak_rss = self.peak_pss = self.peak_processes = 0
        self._start_cpu: dict[int, float] = {}
        self._last_cpu: dict[int, float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def _sample(self) -> None:
        sample = tree_sample(self.root)
        self.peak_rss = max(self.peak_rss, sum(rss for _, rss, _ in sample.values()))
        self.peak_pss = max(self.peak_pss, sum(pss if pss is not None else rss for _, rss, pss in sample.values()))
        self.peak_processes = max(self.peak_processes, len(sample))
        for pid, (cpu, _, _) in sample.items():
            self._last_cpu[pid] = cpu

    def _loop(self) -> None:
        while not self._stop.wait(self.interval):
            self._sample()

    @property
    def cpu_seconds(self) -> float:
        """CPU time the tree spent while sampled (a process that exits loses its last interval at most)."""
        return sum(cpu - self._start_cpu.get(pid, 0.0) for pid, cpu in self._last_cpu.items())

    def __enter__(self) -> TreeSampler:
        self._start_cpu = {pid: cpu for pid, (cpu, _, _) in tree_sample(self.root).items()}
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self._sample()


def driver_peak_rss() -> int:
    """This process's high-water RSS in bytes.

    VmHWM, not ru_maxrss: Linux carries ru_maxrss across exec, so a process
    started by a large parent would report the parent's size.
    """
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux
