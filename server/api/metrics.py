"""Prometheus metrics of the hub, read from its live state at scrape time.

One registry per app (no process-global state), so tests may build many apps.
/api/metrics needs no login (Prometheus scrapes it; the proxy keeps it on the lab
network), so nothing here names a session or a student: per-session figures are folded
into their worker (missed ticks summed, step times the worst session's). That also keeps
one series per worker instead of a new one for every attempt.
"""

from __future__ import annotations

from collections import Counter

from fillsim.server.hub import Hub
from prometheus_client import CollectorRegistry
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily
from prometheus_client.registry import Collector


class HubCollector(Collector):
    def __init__(self, hub: Hub) -> None:
        self.hub = hub

    def collect(self):
        hub = self.hub
        entries = hub.directory.entries()
        yield GaugeMetricFamily("fillsim_live_sessions", "sessions running on this lab's hub",
                                value=len(hub.registry))
        yield GaugeMetricFamily("fillsim_workers", "simulation workers online",
                                value=len(entries))
        tick = GaugeMetricFamily("fillsim_worker_tick_hz", "tick rate of a worker's loop",
                                 labels=["worker"])
        load = GaugeMetricFamily("fillsim_worker_load", "fraction of the tick budget used",
                                 labels=["worker"])
        missed = GaugeMetricFamily("fillsim_session_missed_ticks",
                                   "deadlines the live sessions of a worker missed (sum)",
                                   labels=["worker"])
        step = GaugeMetricFamily("fillsim_session_step_time_us",
                                 "physics step time, the worst live session of a worker",
                                 labels=["worker", "quantile"])
        refused_poses: Counter[str] = Counter()
        for entry in entries:
            if entry.capacity is not None:
                tick.add_metric([entry.worker_id], entry.capacity.tick_hz)
                load.add_metric([entry.worker_id], entry.capacity.load)
            if entry.stats:
                missed.add_metric([entry.worker_id], sum(s.missed_ticks for s in entry.stats))
                step.add_metric([entry.worker_id, "0.5"],
                                max(s.step_time_p50_us for s in entry.stats))
                step.add_metric([entry.worker_id, "0.99"],
                                max(s.step_time_p99_us for s in entry.stats))
            for s in entry.stats:
                refused_poses.update(s.poses_refused)
        yield from (tick, load, missed, step)
        poses = GaugeMetricFamily("fillsim_session_poses_refused",
                                  "poses the workers refused, live sessions", labels=["reason"])
        for reason, n in sorted(refused_poses.items()):
            poses.add_metric([reason], n)
        yield poses
        messages, refused = hub.counters.snapshot()
        msg = CounterMetricFamily("fillsim_zenoh_messages", "zenoh messages the hub received",
                                  labels=["channel"])
        for channel, n in sorted(messages.items()):
            msg.add_metric([channel], n)
        yield msg
        ref = CounterMetricFamily("fillsim_zenoh_refused", "zenoh messages the hub refused",
                                  labels=["reason"])
        for reason, n in sorted(refused.items()):
            ref.add_metric([reason], n)
        yield ref
        yield GaugeMetricFamily("fillsim_websocket_viewers", "WebSocket frame viewers",
                                value=hub.relay.viewer_count())
        yield CounterMetricFamily("fillsim_websocket_frames_sent", "frames sent to viewers",
                                  value=hub.counters.frames_sent)
        stats = hub.store.writer.stats
        yield CounterMetricFamily("fillsim_store_rows_written", "rows the writer committed",
                                  value=stats.rows_written)
        yield CounterMetricFamily("fillsim_store_rows_dropped", "rows lost to a full queue",
                                  value=stats.rows_dropped)


def make_registry(hub: Hub) -> CollectorRegistry:
    registry = CollectorRegistry(auto_describe=False)
    registry.register(HubCollector(hub))
    return registry
