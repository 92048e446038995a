"""Simulated device: a hand on a scripted trajectory, felt through a mass-spring-damper arm.

The hand's intent is the trajectory's target; the arm (mass m) follows it through a
spring K_h and damper B_h, and the device force acts on that mass, so a wall stops the
hand and a sticky material drags it, as with a student's arm. Time advances one tick per
read() (not the wall clock), so tests are deterministic however the machine is loaded.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..trajectory import Trajectory, load_trajectory
from .base import Device, DeviceLimits, DeviceState


class SimulatedHand(Device):
    def __init__(
        self,
        trajectory: str | Path | Trajectory = "class1_fill",
        tick_s: float = 0.001,
        anchor=(0.0, 0.0, 0.0),
        mass: float = 0.15,  # kg: hand, pen grip and device effector
        hand_stiffness: float = 300.0,  # N/m: a relaxed grip (arm impedance)
        hand_damping_ratio: float = 0.3,
        max_force: float = 8.0,
        device_damping: float = 0.0,
        substeps: int = 4,
        loop: bool | None = None,
        pace: float = 1.0,
    ) -> None:
        # pace: trajectory seconds per wall second. Below 1 the scripted student slows
        # down to a simulation that runs slower than real time (Warp on a CPU), so that
        # what it does (press, hold a cure) lasts as long in simulated time as written.
        # The arm's dynamics run at that pace too: at 0.2x an arm integrated in wall time
        # rang 5x faster than the material it pressed (a 15 Hz arm mode seen as 70 Hz in
        # simulated time), jerking the tool by +-0.3 mm every 10 ms of simulation.
        if not (math.isfinite(pace) and 0.0 < pace <= 1.0):
            raise ValueError(f"pace must be in (0, 1], not {pace}")
        self.pace = float(pace)
        self.traj = trajectory if isinstance(trajectory, Trajectory) else load_trajectory(
            trajectory
        )
        if loop is not None:
            self.traj.loop = loop
        self.name = f"sim:{self.traj.name}"
        self.dt = tick_s
        self.anchor = np.asarray(anchor, dtype=np.float64).reshape(3)
        self.m = mass
        self.k_h = hand_stiffness
        self.b_h = 2.0 * hand_damping_ratio * math.sqrt(hand_stiffness * mass)
        self.substeps = substeps
        self.limits = DeviceLimits(max_force=max_force, damping=device_damping)
        self.t = 0.0
        p0, _, q0, _, self.phase = self.traj.sample(0.0)
        self.x = self.anchor + p0
        self.v = np.zeros(3)
        self.q = q0
        self.buttons = 0
        self.force = np.zeros(3)

    @property
    def finished(self) -> bool:
        return not self.traj.loop and self.t >= self.traj.duration

    def read(self) -> DeviceState:
        # The target is sampled once per tick (it moves at hand speeds); the arm is
        # integrated in substeps because the coupling spring makes it stiffer.
        step = self.dt * self.pace
        p, v_t, self.q, self.buttons, self.phase = self.traj.sample(self.t + step)
        v_t = v_t * self.pace
        target = self.anchor + p
        h = step / self.substeps
        drive = self.k_h * target + self.b_h * v_t + self.force
        c_v = self.b_h + self.limits.damping
        x, v = self.x, self.v
        for _ in range(self.substeps):
            v = v + (h / self.m) * (drive - self.k_h * x - c_v * v)  # semi-implicit Euler
            x = x + h * v
        self.x, self.v = x, v
        self.t += step
        return DeviceState(x.copy(), np.array(self.q, dtype=np.float64), self.buttons)

    def set_force(self, force: np.ndarray) -> None:
        self.force = np.array(force, dtype=np.float64)

    def close(self) -> None:
        self.force = np.zeros(3)
