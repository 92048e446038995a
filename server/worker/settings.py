"""Tunable numbers of the simulation worker, with their units, in one place."""

from __future__ import annotations

from dataclasses import dataclass, replace

CPU_SCALE = 0.25  # default exercise scale on Warp's CPU device
GPU_SUBSTEPS = 16
CPU_SUBSTEPS = 8
# Accepted ranges, checked when the settings are made (a worker's start, not its first
# session). The scale range is the exercise builder's (server/exercise/build.py).
MIN_SCALE, MAX_SCALE = 0.01, 1000.0
MAX_TICK_HZ = 10_000.0  # also the hub's bound (server/settings.py)
# The solver's shapes by name -> BatchedSolver(scene_blocks=...): `fillsim serve
# --solver-shape`, `fillsim bench --shape` (the hub's Settings lists the same names).
SOLVER_SHAPES: dict[str, bool | None] = {"auto": None, "launches": False, "blocks": True}


@dataclass(frozen=True)
class WorkerSettings:
    tick_hz: float = 1000.0  # haptic tick rate; one solver step() per tick
    # Physics substeps per tick; dt = 1 / (tick_hz * substeps). None: GPU_SUBSTEPS on a GPU
    # (dt 62.5 us: the built-in exercises at full scale need <= 97 us for the pressure wave
    # and, with the calibrated pastes, down to ~76 us for viscosity), CPU_SUBSTEPS on the CPU
    # (dt 125 us, inside the bounds at CPU_SCALE, >= 154 us). A start whose scene needs a
    # smaller dt than the worker's is refused.
    substeps: int | None = None
    max_sessions: int = 8
    # Exercise scale when StartSession.scale is None; None: 1 on a GPU, CPU_SCALE on the CPU
    # (a full-scale scene steps at a few per cent of real time on a 2-core CPU).
    scale: float | None = None
    max_tool_speed: float = 0.5  # m/s; a pose that jumps farther in one tick is clamped
    max_tool_angular_speed: float = 20.0  # rad/s; same for the rotation
    disconnect_after_s: float = 0.5  # no pose for this long while running: disconnect event
    idle_pause_after_s: float = 60.0  # no pose for this long: the session is paused
    idle_end_after_s: float = 300.0  # no pose for this long: the session ends as idle_ended
    # A pause someone asked for (a tutor's talk, a replay held to look at) is not idleness:
    # it ends as idle_ended only this long after the request or the last pose, whichever
    # came later, so a lab's forgotten pauses still give their slot back.
    held_pause_end_after_s: float = 1800.0
    frame_hz: float = 60.0  # particle frames to the hub
    keyframe_every_s: float = 1.0
    telemetry_hz: float = 100.0  # samples per simulated second
    telemetry_batch_s: float = 0.1  # wall seconds between telemetry batches
    score_hz: float = 2.0  # live scores for the frames
    advance_hz: float = 100.0  # attempt.advance() calls per simulated second (curing)
    excessive_force_n: float = 8.0  # tool force that raises an excessive_force event
    ended_keep_s: float = 60.0  # an ended session stays listed (and answers ENDED) this long
    rpc_timeout_s: float = 60.0  # how long an rpc waits for the loop thread
    stats_window: int = 4096  # step times kept per session for p50/p99
    # Python's GIL switch interval while the worker runs (s); None leaves it alone. Each
    # Warp launch releases the GIL, and taking it back from a busy thread (scoring, zenoh
    # callbacks) waits up to this long: the default 5 ms would stall a 1 ms tick.
    gil_switch_interval_s: float | None = 0.0005
    # The solver's shape (BatchedSolver.scene_blocks): "auto" its own choice (scene blocks
    # on the CPU, the launch path on CUDA until measured there), "launches" one launch per
    # phase, "blocks" whole steps in one launch (scenes up to 8 192 slots; the built-in
    # exercises at scale 1 have 3 400-4 200). `fillsim bench --shape` compares them on the
    # lab's GPU.
    solver_shape: str = "auto"

    def __post_init__(self) -> None:
        if not 0.0 < self.tick_hz <= MAX_TICK_HZ:
            raise ValueError(f"tick_hz must be in (0, {MAX_TICK_HZ:g}] Hz, got {self.tick_hz:g}")
        if self.substeps is not None and self.substeps < 1:
            raise ValueError(f"substeps must be at least 1, got {self.substeps}")
        if self.max_sessions < 1:
            raise ValueError(f"max_sessions must be at least 1, got {self.max_sessions}")
        for name in ("idle_pause_after_s", "idle_end_after_s", "held_pause_end_after_s"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name):g}")
        if self.idle_end_after_s < self.idle_pause_after_s:
            raise ValueError("idle_end_after_s must not be shorter than idle_pause_after_s")
        if self.solver_shape not in SOLVER_SHAPES:
            raise ValueError(f"solver_shape must be one of {', '.join(SOLVER_SHAPES)}, "
                             f"got {self.solver_shape!r}")
        if self.scale is not None and not MIN_SCALE <= self.scale <= MAX_SCALE:
            raise ValueError(f"scale must be in [{MIN_SCALE:g}, {MAX_SCALE:g}], "
                             f"got {self.scale:g}")

    def for_device(self, is_gpu: bool) -> WorkerSettings:
        """These settings with the device-dependent defaults filled in."""
        if self.substeps is not None:
            return self
        return replace(self, substeps=GPU_SUBSTEPS if is_gpu else CPU_SUBSTEPS)

    def default_scale(self, is_gpu: bool) -> float:
        if self.scale is not None:
            return self.scale
        return 1.0 if is_gpu else CPU_SCALE

    @property
    def period_s(self) -> float:
        return 1.0 / self.tick_hz

    @property
    def dt(self) -> float:
        if self.substeps is None:
            raise ValueError("substeps is device-dependent: use for_device() first")
        return 1.0 / (self.tick_hz * self.substeps)

    @property
    def max_step_m(self) -> float:
        """Farthest the tool may move in one tick of simulated time."""
        return self.max_tool_speed * self.period_s
