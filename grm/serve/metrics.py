"""Prometheus-style counters and histograms of the service, rendered as text at /metrics."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

LATENCY_BUCKETS = (0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0)  # seconds
BATCH_BUCKETS = (1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024)  # hops


class Histogram:
    def __init__(self, buckets: Sequence[float]):
        self.buckets, self.counts, self.sum, self.count = tuple(buckets), [0] * len(buckets), 0.0, 0

    def observe(self, value: float) -> None:
        self.sum, self.count = self.sum + value, self.count + 1
        for i, edge in enumerate(self.buckets):
            if value <= edge:
                self.counts[i] += 1

    def lines(self, name: str) -> list[str]:
        out = [f"# TYPE {name} histogram"]
        out += [f'{name}_bucket{{le="{edge}"}} {n}' for edge, n in zip(self.buckets, self.counts, strict=True)]
        return out + [
            f'{name}_bucket{{le="+Inf"}} {self.count}',
            f"{name}_sum {self.sum}",
            f"{name}_count {self.count}",
        ]


class Metrics:
    def __init__(self):
        self.requests: Counter[tuple[str, int]] = Counter()  # (route, status) -> count
        self.latency = Histogram(LATENCY_BUCKETS)
        self.batch_size = Histogram(BATCH_BUCKETS)
        self.model_errors = 0
        self.queue_depth = 0  # hops waiting for a batch
        self.sessions = 0

    def render(self) -> str:
        lines = ["# TYPE grm_requests_total counter"]
        lines += [f'grm_requests_total{{route="{route}",status="{status}"}} {n}'
                  for (route, status), n in sorted(self.requests.items())]  # fmt: skip
        lines += self.latency.lines("grm_request_seconds") + self.batch_size.lines("grm_batch_hops")
        lines += ["# TYPE grm_model_errors_total counter", f"grm_model_errors_total {self.model_errors}",
                  "# TYPE grm_queue_hops gauge", f"grm_queue_hops {self.queue_depth}",
                  "# TYPE grm_sessions gauge", f"grm_sessions {self.sessions}"]  # fmt: skip
        return "\n".join(lines) + "\n"
