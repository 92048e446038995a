"""Worker: the simulation side of a lab, one per GPU (or one on Warp's CPU device).

Owns one BatchedSolver (created on the loop thread, which alone launches on it), the
sessions and their Attempts, the pose subscriber, the rpc queryables and the liveliness
token that tells the hub this worker is there. With device=None it uses the GPU when
Warp sees one and says so in the log when it falls back to the CPU.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh
from fillsim.schemas import keys
from fillsim.schemas.control import StatsReply, WorkerCapacity
from fillsim.server.warp_devices import quiet_warp

from .backend import ExerciseBackend
from .intake import UNKNOWN_SESSION, ReceivedPose, Refusal, RefusalCounts, check_pose
from .lifecycle import Lifecycle
from .loop import SimLoop
from .rpc import RpcServer
from .settings import SOLVER_SHAPES, WorkerSettings

log = logging.getLogger(__name__)

MAX_POSE_BYTES = 1024  # anything bigger is refused before it is even copied


def resolve_device(device: str | None) -> tuple[str, bool]:
    """Warp device to use and whether it is a GPU; logs the CPU fallback."""
    import warp as wp

    quiet_warp()
    wp.init()
    if device is None:
        if wp.is_cuda_available():
            device = "cuda:0"
        else:
            log.warning("no GPU found: running on Warp's CPU device "
                        "(steps may be slower than the tick; missed deadlines are counted)")
            device = "cpu"
    dev = wp.get_device(device)
    if dev.is_cpu:
        log.info("simulation device: Warp CPU")
    else:
        log.info("simulation device: %s (%s)", dev.name, dev.alias)
    return device, bool(dev.is_cuda)


class Worker:
    def __init__(
        self,
        session: zenoh.Session,
        lab: str,
        worker_id: str,
        device: str | None = None,
        tick_hz: float = 1000.0,
        max_sessions: int = 8,
        *,
        settings: WorkerSettings | None = None,
        backend: ExerciseBackend | None = None,
        solver_factory: Callable[[str, WorkerSettings], Any] | None = None,
        warmup: bool = True,
    ) -> None:
        keys.worker_token_key(lab, worker_id)  # validates both names
        self.z = session
        self.lab = lab
        self.worker_id = worker_id
        if settings is None:
            settings = WorkerSettings(tick_hz=tick_hz, max_sessions=max_sessions)
        self.settings = settings
        self._device_request = device
        self.device = "cpu"
        self.device_name = "cpu"
        self.is_gpu = False
        if backend is None:
            from .exercise_backend import ExerciseLayerBackend

            backend = ExerciseLayerBackend()
        self.backend = backend
        self._solver_factory = solver_factory or _default_solver
        self._warmup = warmup
        from fillsim.server.solver import SolverBlowup

        self.loop = SimLoop(settings, self._make_solver, SolverBlowup)
        self.lifecycle = Lifecycle(self.loop, session, lab, self.backend)
        self.rpc = RpcServer(self)
        self.refusals = RefusalCounts()  # every refusal of the worker, by reason
        self.unknown_session = 0
        self._sub: Any = None
        self._token: Any = None
        self._started = False
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ lifecycle
    def _make_solver(self) -> Any:
        self.device, self.is_gpu = resolve_device(self._device_request)
        # Device-dependent defaults (substeps) are known only now; everyone reads them here.
        self.settings = self.loop.settings = self.settings.for_device(self.is_gpu)
        t0 = time.perf_counter()
        solver = self._solver_factory(self.device, self.settings)
        self.device_name = _device_name(self.device)
        if self._warmup:
            warm = getattr(self.backend, "warmup", None)
            if callable(warm):
                log.info("compiling the solver's kernels (first start may take minutes)")
                warm(solver)
        log.info("solver ready on %s in %.1f s (dt %.2e s, %d substeps per %.0f Hz tick, "
                 "exercise scale %.2f unless a start names one, solver shape %s)",
                 self.device_name, time.perf_counter() - t0, self.settings.dt,
                 self.settings.substeps, self.settings.tick_hz,
                 self.settings.default_scale(self.is_gpu), self.settings.solver_shape)
        return solver

    def start(self, timeout: float | None = 600.0) -> Worker:
        with self._lock:
            if self._started:
                return self
            interval = self.settings.gil_switch_interval_s
            if interval is not None and sys.getswitchinterval() > interval:
                log.info("GIL switch interval %.1f ms -> %.1f ms for the real-time loop",
                         sys.getswitchinterval() * 1e3, interval * 1e3)
                sys.setswitchinterval(interval)
            self.loop.start(timeout)
            self._sub = self.z.declare_subscriber(keys.all_sessions_key(self.lab, "pose"),
                                                  self._on_pose)
            self.rpc.declare()
            self._token = self.z.liveliness().declare_token(
                keys.worker_token_key(self.lab, self.worker_id))
            self._started = True
        log.info("worker %s of lab %s up", self.worker_id, self.lab)
        return self

    def close(self) -> None:
        with self._lock:
            if not self._started:
                return
            self._started = False
            for item in (self._token, self._sub):
                try:
                    item.undeclare()
                except Exception:  # noqa: BLE001 - the zenoh session may be closing
                    log.debug("undeclare failed", exc_info=True)
            self.rpc.close()
            try:
                self.loop.submit(self.lifecycle.close_all, timeout=30.0)
            except Exception:  # noqa: BLE001 - stop anyway
                log.warning("ending sessions at close failed", exc_info=True)
            self.loop.stop()
        log.info("worker %s closed", self.worker_id)

    def __enter__(self) -> Worker:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ poses
    def _on_pose(self, sample: zenoh.Sample) -> None:
        """Subscriber callback: check and store; never touches the solver."""
        try:
            sid = keys.session_id_from_key(str(sample.key_expr))
        except ValueError:
            return
        s = self.loop.sessions.get(sid)
        if s is None or not s.token:
            self.unknown_session += 1
            self.refusals.add(UNKNOWN_SESSION)
            return
        payload = sample.payload
        if len(payload) > MAX_POSE_BYTES:
            s.refusals.add("oversized")
            self.refusals.add("oversized")
            return
        result = check_pose(payload.to_bytes(), s.token)
        if isinstance(result, Refusal):
            s.refusals.add(result.reason)
            self.refusals.add(result.reason)
            if result.owner:
                s.slot.put_refused(result)
            return
        s.slot.put(ReceivedPose(result, time.monotonic_ns()))

    # ------------------------------------------------------------------ facts
    def capacity(self) -> WorkerCapacity:
        live = sum(1 for s in list(self.loop.sessions.values()) if s.live)
        return WorkerCapacity(
            worker_id=self.worker_id, device=self.device_name, is_gpu=self.is_gpu,
            max_sessions=self.settings.max_sessions, live_sessions=live,
            tick_hz=self.settings.tick_hz,
            load=self.loop.step_times.percentile(50) / (1e6 * self.settings.period_s),
        )

    def stats(self, session_id: str | None = None) -> StatsReply:
        now = time.monotonic_ns()
        sessions = [s for s in list(self.loop.sessions.values())
                    if session_id is None or s.session_id == session_id]
        if session_id is not None and not sessions:
            raise KeyError(f"no session {session_id} on this worker")
        return StatsReply(
            worker_id=self.worker_id,
            sessions=[s.stats(now) for s in sessions],
            ticks=self.loop.clock.ticks,
            missed_ticks=self.loop.clock.missed,
            poses_unknown_session=self.unknown_session,
            poses_refused=self.refusals.snapshot(),
        )


def _default_solver(device: str, settings: WorkerSettings) -> Any:
    from fillsim.server.solver import BatchedSolver

    return BatchedSolver(dt=settings.dt, substeps=settings.substeps, device=device,
                         scene_blocks=SOLVER_SHAPES[settings.solver_shape])


def _device_name(device: str) -> str:
    import warp as wp

    dev = wp.get_device(device)
    return "cpu" if dev.is_cpu else str(dev.name)
