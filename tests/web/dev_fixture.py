"""A stand-in hub for developing the web pages before (or without) the real server.

Serves web/ at /, web/node_modules at /vendor/, the wire layouts at /schemas/, and a small
fake of the hub's API (same routes' shapes and bodies as schemas/api.py, operation ids the
web uses) with a toy simulation streamed over the real binary FRAME/STATIC encoders.
Not used by the committed browser tests, which run against the real server.

    .venv/bin/python tests/web/dev_fixture.py --port 8765

With `--bench-particles N` every session is instead a render benchmark's scene
(tests/benchmarks/render_bench.py): N filling particles packed in the cavity, every one
moving in every frame, streamed at 60 frames/s.
"""

import argparse
import asyncio
import contextlib
import math
import secrets
import time
from collections import deque
from pathlib import Path
from typing import Annotated

import numpy as np
from fastapi import Depends, FastAPI, Form, HTTPException, WebSocket, WebSocketDisconnect
from fastapi.responses import JSONResponse
from fastapi.security import OAuth2PasswordBearer
from fastapi.staticfiles import StaticFiles
from fillsim.schemas import wire
from fillsim.schemas.api import FRAME_ACK_WINDOW
from fillsim.server.api.routes.live import Receipts, read_receipts

ROOT = Path(__file__).resolve().parents[2]
WEB = ROOT / "web"

USERS = {
    "student1": {
        "id": 1,
        "role": "student",
        "full_name": "Ada Student",
        "password": "student-pass",
    },
    "student2": {
        "id": 2,
        "role": "student",
        "full_name": "Ben Student",
        "password": "student-pass",
    },
    "tutor1": {"id": 3, "role": "tutor", "full_name": "Dr Tutor", "password": "tutor-pass"},
}
EXERCISES = [
    {
        "name": "box_practice",
        "title": "Box practice",
        "description": "A box cavity",
        "material": "composite",
        "time_limit_s": 600.0,
        "available": True,
    },
    {
        "name": "class1_molar",
        "title": "Class I molar",
        "description": "Occlusal cavity",
        "material": "composite",
        "time_limit_s": 900.0,
        "available": True,
    },
]
LO = np.array([-0.006, -0.006, -0.004], np.float32)
HI = np.array([0.006, 0.006, 0.004], np.float32)
CAV = 0.003  # half width of the cavity, m; floor at z = -0.002, top at z = 0
SPACING = 0.0003


def _box_mesh():
    """A tooth block with an open box cavity, as vertices and faces."""
    v, f = [], []

    def quad(a, b, c, d):
        i = len(v)
        v.extend([a, b, c, d])
        f.extend([[i, i + 1, i + 2], [i, i + 2, i + 3]])

    s, c, fl, bot = 0.005, CAV, -0.002, -0.004
    # top with a hole: four strips
    quad((-s, -s, 0), (s, -s, 0), (s, -c, 0), (-s, -c, 0))
    quad((-s, c, 0), (s, c, 0), (s, s, 0), (-s, s, 0))
    quad((-s, -c, 0), (-c, -c, 0), (-c, c, 0), (-s, c, 0))
    quad((c, -c, 0), (s, -c, 0), (s, c, 0), (c, c, 0))
    # outer sides and bottom
    quad((-s, -s, bot), (s, -s, bot), (s, -s, 0), (-s, -s, 0))
    quad((s, s, bot), (-s, s, bot), (-s, s, 0), (s, s, 0))
    quad((-s, s, bot), (-s, -s, bot), (-s, -s, 0), (-s, s, 0))
    quad((s, -s, bot), (s, s, bot), (s, s, 0), (s, -s, 0))
    quad((-s, -s, bot), (-s, s, bot), (s, s, bot), (s, -s, bot))
    # cavity walls and floor
    quad((-c, -c, fl), (c, -c, fl), (c, -c, 0), (-c, -c, 0))
    quad((c, c, fl), (-c, c, fl), (-c, c, 0), (c, c, 0))
    quad((-c, c, fl), (-c, -c, fl), (-c, -c, 0), (-c, c, 0))
    quad((c, -c, fl), (c, c, fl), (c, c, 0), (c, -c, 0))
    quad((-c, -c, fl), (-c, c, fl), (c, c, fl), (c, -c, fl))
    return np.array(v, np.float32), np.array(f, np.uint32)


def _wall_particles(spacing: float = SPACING):
    g = np.arange(-CAV, CAV + 1e-9, spacing)
    floor = np.array([(x, y, -0.002 - spacing / 2) for x in g for y in g])
    zs = np.arange(-0.002, 0.0, spacing)
    sides = []
    for z in zs:
        for t in g:
            sides += [
                (t, -CAV - spacing / 2, z),
                (t, CAV + spacing / 2, z),
                (-CAV - spacing / 2, t, z),
                (CAV + spacing / 2, t, z),
            ]
    return np.concatenate([floor, np.array(sides)]).astype(np.float32)


def _item(name, value, unit, pass_at, repair_at, higher=True):
    if higher:
        band = "pass" if value >= pass_at else "repair" if value >= repair_at else "fail"
    else:
        band = "pass" if value <= pass_at else "repair" if value <= repair_at else "fail"
    return {
        "name": name,
        "value": value,
        "unit": unit,
        "criterion": "",
        "band": band,
        "limits": {"pass_at": pass_at, "repair_at": repair_at, "higher_is_better": higher},
    }


def _scores(fill, void, over, max_force, t):
    """A Scores-shaped dict (fillsim.schemas.scores) for the toy attempt."""
    items = [
        _item("fill", fill, "1", 0.95, 0.85),
        _item("voids", void, "m^3", 0.05e-9, 0.2e-9, higher=False),
        _item("overfill", over, "m^3", 1e-9, 3e-9, higher=False),
        _item("peak_force", max_force, "N", 2.2, 3.0, higher=False),
    ]
    order = {"pass": 0, "repair": 1, "fail": 2}
    overall = max((i["band"] for i in items), key=order.get)
    return {
        "fill_fraction": fill,
        "voids": {"count": 1, "total_volume_m3": void, "largest_volume_m3": void},
        "overfill_volume_m3": over,
        "time_used_s": t,
        "time_limit_s": 600.0,
        "items": items,
        "overall": overall,
        "condensation": {"peak_force_n": max_force, "range_pa": [0.2e6, 0.9e6]},
    }


class ToySim:
    """Particles that fall into the box and settle on a height field; a spring tool."""

    def __init__(self, sid: str, student_id: int, exercise: str, attempt_id: int):
        self.sid, self.student_id, self.exercise, self.attempt_id = (
            sid,
            student_id,
            exercise,
            attempt_id,
        )
        self.started_at = time.time()
        self.status = "running"
        self.seq = 0
        self.t = 0.0
        self.pos = np.zeros((0, 3), np.float32)
        self.vel = np.zeros((0, 3), np.float32)
        self.state = np.zeros(0, np.uint8)
        self.increment = 0
        self.tool = np.array([0.0, 0.0, 0.003], np.float32)
        self.force = np.zeros(3, np.float32)
        self.samples: list[tuple] = []
        self.events: list[dict] = []
        self.ended_at = None
        self.scores = None

    def dispense(self):
        self.increment += 1
        n = 350
        rng = np.random.default_rng(self.increment)
        blob = rng.normal(0, 0.0007, (n, 3)) + np.array([self.tool[0], self.tool[1], 0.0025])
        self.pos = np.concatenate([self.pos, blob.astype(np.float32)])
        self.vel = np.concatenate([self.vel, np.zeros((n, 3), np.float32)])
        self.state = np.concatenate([self.state, np.full(n, self.increment, np.uint8)])
        self.events.append(
            {
                "t": self.t,
                "kind": "dispense",
                "data": {"increment": self.increment},
                "wall_time": time.time(),
            }
        )

    def cure(self):
        self.state |= wire.FRAME_STATE_CURED
        self.events.append({"t": self.t, "kind": "cure", "data": {}, "wall_time": time.time()})

    def step(self, dt: float):
        if self.status != "running":
            return
        self.t += dt
        if len(self.pos):
            self.vel[:, 2] -= 9.81 * dt * 0.05
            self.pos += self.vel * dt
            # settle on a height field over the cavity floor
            inside = (np.abs(self.pos[:, 0]) < CAV) & (np.abs(self.pos[:, 1]) < CAV)
            cell = np.floor((self.pos[:, :2] + CAV) / SPACING).astype(int)
            key = cell[:, 0] * 1000 + cell[:, 1]
            order = np.argsort(self.pos[:, 2])
            heights: dict[int, float] = {}
            for i in order:
                if not inside[i]:
                    floor = 0.0
                else:
                    floor = heights.get(int(key[i]), -0.002)
                if self.pos[i, 2] < floor:
                    self.pos[i, 2] = floor
                    self.vel[i] = 0
                if inside[i]:
                    heights[int(key[i])] = max(
                        heights.get(int(key[i]), -0.002), self.pos[i, 2] + SPACING
                    )
            self.pos[:, :2] = np.clip(self.pos[:, :2], -CAV + 1e-5, CAV - 1e-5)
        # tool force: a spring against the material under the tip
        pen = 0.0
        if len(self.pos):
            d = np.linalg.norm(self.pos - self.tool, axis=1)
            near = d < 0.0012
            pen = float(near.sum()) * 2e-6
        self.force = np.array([0.0, 0.0, min(pen * 2500.0, 30.0)], np.float32)
        self.samples.append((self.t, *self.tool.tolist(), 0, 0, 0, 1, *self.force.tolist()))

    def metrics(self):
        inside = (np.abs(self.pos[:, 0]) < CAV) & (self.pos[:, 2] < 0) if len(self.pos) else []
        fill = min(float(np.sum(inside)) * SPACING**3 / (2 * CAV * 2 * CAV * 0.002), 1.0)
        over = float(np.sum(self.pos[:, 2] > 0)) * SPACING**3 if len(self.pos) else 0.0
        return fill, 0.2e-9 * max(0, 1 - fill), over

    def frame(self, keyframe: bool, last_q) -> tuple[bytes, np.ndarray]:
        """The frame a viewer who has `last_q` needs, and what it has afterwards."""
        q = wire.quantise(self.pos, LO, HI) if len(self.pos) else np.zeros((0, 3), np.uint16)
        n = len(q)
        if keyframe or last_q is None or len(last_q) != n:
            keyframe = True
            idx = np.arange(n, dtype=np.uint32)
        else:
            moved = np.any(q != last_q, axis=1)
            idx = np.nonzero(moved)[0].astype(np.uint32)
        return self._encode(self.t, idx, q[idx], self.state[idx], n, keyframe), q

    def _encode(self, sim_time: float, idx, quantised, state, n_slots: int,
                keyframe: bool) -> bytes:
        """The next FRAME of this session with these slots, its tool and its scores."""
        fill, void, over = self.metrics()
        flags = (wire.FRAME_KEYFRAME if keyframe else 0) | (
            wire.FRAME_ENDED if self.status == "ended" else 0
        )
        self.seq += 1
        return wire.encode_frame(
            self.seq,
            sim_time=sim_time,
            bounds_lo=LO,
            bounds_hi=HI,
            indices=idx,
            quantised=quantised,
            state=state,
            n_slots=n_slots,
            tool_position=self.tool,
            tool_force=self.force,
            fill=fill,
            void_volume=void,
            overfill_volume=over,
            time_left=max(0.0, 600.0 - self.t),
            flags=flags,
        )

    def attempt(self):
        return {
            "attempt_id": self.attempt_id,
            "session_id": self.sid,
            "student_id": self.student_id,
            "student_username": next(k for k, u in USERS.items() if u["id"] == self.student_id),
            "exercise": self.exercise,
            "worker_id": "w0",
            "status": self.status,
            "started_at": self.started_at,
            "ended_at": self.ended_at,
            "end_reason": "",
            "scores": self.scores,
        }


def bench_spacing(n: int) -> float:
    """Particle spacing that packs n particles into the cavity (a finer scene for more)."""
    return (2 * CAV * 2 * CAV * 0.002 / n) ** (1 / 3)


class BenchSim(ToySim):
    """A render benchmark's scene: n particles on a lattice filling the cavity, each
    jiggling around its site with its own phase so that every one moves in every frame
    (the worst case of a live stream); the tool circles above. The motion loops over
    PERIOD frames, quantised once, so the fixture spends its CPU on sending, not on
    computing, and leaves the (shared) cores to the browser being measured. A frame's
    sim_time is the wall-clock time since the session started, at encoding: a viewer on
    the same machine can tell how old a frame is when it draws it."""

    PERIOD = 60

    def __init__(self, n: int, *args):
        super().__init__(*args)
        s = bench_spacing(n)
        k = int(2 * CAV / s)
        i = np.arange(n)
        site = np.stack(
            [
                -CAV + s / 2 + (i % k) * s,
                -CAV + s / 2 + (i // k % k) * s,
                -0.002 + s / 2 + (i // (k * k)) * s,
            ],
            axis=1,
        )
        rng = np.random.default_rng(n)
        phase = rng.uniform(0, 2 * np.pi, (n, 3))
        amp = 0.25 * s
        self.frames_q = [
            wire.quantise(
                (site + amp * np.sin(phase + 2 * np.pi * f / self.PERIOD)).astype(np.float32),
                LO,
                HI,
            )
            for f in range(self.PERIOD)
        ]
        self.pos = site.astype(np.float32)
        # four increments by height, so the palette shows as in a layered filling
        layer = (site[:, 2] - site[:, 2].min()) / max(np.ptp(site[:, 2]), 1e-9)
        self.state = (1 + np.minimum(layer * 4, 3)).astype(np.uint8)
        self.idx = np.arange(n, dtype=np.uint32)
        self.fixed_metrics = super().metrics()
        self.k = 0

    def step(self, dt: float):
        if self.status != "running":
            return
        self.t += dt
        a = 2 * np.pi * self.t / 2.0
        self.tool = np.array([0.0015 * np.cos(a), 0.0015 * np.sin(a), 0.0015], np.float32)

    def metrics(self):
        return self.fixed_metrics

    def frame(self, keyframe: bool, last_q) -> tuple[bytes, np.ndarray]:
        q = self.frames_q[self.k % self.PERIOD]
        self.k += 1
        data = self._encode(time.time() - self.started_at, self.idx, q, self.state, len(q),
                            keyframe)
        return data, q


def create_app(bench_particles: int | None = None) -> FastAPI:
    """The stand-in hub; with `bench_particles`, sessions are BenchSim scenes of that size."""

    @contextlib.asynccontextmanager
    async def lifespan(_app):
        task = asyncio.create_task(stepper())
        yield
        task.cancel()

    app = FastAPI(title="FillSim dev fixture", openapi_url="/api/openapi.json", lifespan=lifespan)
    oauth = OAuth2PasswordBearer(tokenUrl="/api/auth/token")
    tokens: dict[str, str] = {}
    sims: dict[str, ToySim] = {}
    finished: list[ToySim] = []
    mesh_v, mesh_f = _box_mesh()
    wall_spacing = bench_spacing(bench_particles) if bench_particles else SPACING
    static = wire.encode_static(
        0,
        bounds_lo=LO,
        bounds_hi=HI,
        wall_positions=_wall_particles(wall_spacing),
        vertices=mesh_v,
        faces=mesh_f,
    )

    def user(token: Annotated[str, Depends(oauth)]):
        name = tokens.get(token)
        if not name:
            raise HTTPException(401, "not logged in")
        return {"username": name, **USERS[name]}

    CurrentUser = Annotated[dict, Depends(user)]

    def public(name):
        u = USERS[name]
        return {
            "id": u["id"],
            "username": name,
            "full_name": u["full_name"],
            "role": u["role"],
            "is_active": True,
            "created_at": 0.0,
        }

    def sim_of(session_id: str, u) -> ToySim:
        s = sims.get(session_id) or next((x for x in finished if x.sid == session_id), None)
        if not s or (u["role"] == "student" and s.student_id != u["id"]):
            raise HTTPException(404, "no such session")
        return s

    @app.post("/api/auth/token", operation_id="login_access_token")
    def token(username: Annotated[str, Form()], password: Annotated[str, Form()]):
        u = USERS.get(username)
        if not u or u["password"] != password:
            raise HTTPException(401, "Incorrect username or password")
        t = secrets.token_urlsafe(16)
        tokens[t] = username
        return {
            "access_token": t,
            "token_type": "bearer",
            "expires_in": 3600,
            "role": u["role"],
            "user_id": u["id"],
        }

    @app.get("/api/users/me", operation_id="read_user_me")
    def me(u: CurrentUser):
        return public(u["username"])

    @app.get("/api/exercises", operation_id="list_exercises")
    def exercises(u: CurrentUser):
        return EXERCISES

    @app.get("/api/cohorts", operation_id="list_cohorts")
    def cohorts(u: CurrentUser):
        return [{"id": 1, "name": "BDS year 2", "lab": "lab", "created_at": 0.0}]

    assignments: list[dict] = []

    @app.post("/api/assignments", operation_id="create_assignment")
    def assign(body: dict, u: CurrentUser):
        a = {
            "id": len(assignments) + 1,
            "exercise": body["exercise"],
            "cohort_id": body["cohort_id"],
            "created_by": u["id"],
            "created_at": time.time(),
            "due_at": body.get("due_at"),
        }
        assignments.append(a)
        return a

    @app.get("/api/assignments", operation_id="list_assignments")
    def list_assign(u: CurrentUser):
        return assignments

    @app.post("/api/sessions", operation_id="start_session")
    def start(body: dict, u: CurrentUser):
        sid = secrets.token_urlsafe(8).replace("-", "x")
        args = (sid, u["id"], body["exercise"], len(sims) + len(finished) + 1)
        s = BenchSim(bench_particles, *args) if bench_particles else ToySim(*args)
        sims[sid] = s
        return {
            "session_id": sid,
            "attempt_id": s.attempt_id,
            "token_hex": "00" * 16,
            "lab": "lab",
            "worker_id": "w0",
            "zenoh_endpoints": [],
            "key_prefix": "",
            "pose_key": "",
            "force_key": "",
            "frames_path": f"/api/sessions/{sid}/frames",
        }

    def state_of(s: ToySim):
        fill, void, over = s.metrics()
        return {
            "attempt": s.attempt(),
            "live": {
                "sim_time": s.t,
                "fill": fill,
                "void_volume": void,
                "overfill_volume": over,
                "time_left": 600 - s.t,
                "tool_position": s.tool.tolist(),
                "tool_force": s.force.tolist(),
                "paused": False,
                "ended": s.status != "running",
                "frames_received": s.seq,
                "viewers": 1,
            },
            "stats": {"client_rtt_ms": 3.2, "poses_received": 10, "last_pose_age_s": 0.1},
        }

    @app.get("/api/sessions", operation_id="list_sessions")
    def list_sessions(u: CurrentUser, live: bool = False):
        pool = list(sims.values()) + ([] if live else finished)
        return [s.attempt() for s in pool if u["role"] != "student" or s.student_id == u["id"]]

    @app.get("/api/sessions/{session_id}", operation_id="read_session")
    def get_session(session_id: str, u: CurrentUser):
        return state_of(sim_of(session_id, u))

    @app.post("/api/sessions/{session_id}/pose", operation_id="drive_session")
    def pose(session_id: str, body: dict, u: CurrentUser):
        s = sim_of(session_id, u)
        s.tool = np.array(body["position"], np.float32)
        f = s.force.tolist()
        return {
            "seq": s.seq,
            "force": {
                "answers_seq": 0,
                "flags": 0,
                "force": f,
                "torque": [0, 0, 0],
                "contact_normal": [0, 0, 1],
                "stiffness": 0,
                "penetration": 0,
                "proxy_position": s.tool.tolist(),
                "step_time_us": 50,
            },
        }

    def command(session_id, u, action):
        s = sim_of(session_id, u)
        if action == "dispense":
            s.dispense()
        elif action == "cure":
            s.cure()
        elif action == "reset":
            s.pos = s.pos[:0]
            s.vel = s.vel[:0]
            s.state = s.state[:0]
            s.increment = 0
        elif action == "end":
            s.status = "ended"
            s.ended_at = time.time()
            fill, void, over = s.metrics()
            mf = max((r[10] for r in s.samples), default=0.0)
            s.scores = _scores(fill, void, over, mf, s.t)
            sims.pop(s.sid, None)
            finished.append(s)
        return {"session_id": session_id, "action": action, "ok": True, "data": {}}

    def make_endpoint(action: str):
        def endpoint(session_id: str, u: CurrentUser):
            return command(session_id, u, action)

        return endpoint

    for action in ("dispense", "cure", "reset", "end"):
        op = f"{action}_session"

        app.add_api_route(
            f"/api/sessions/{{session_id}}/{action}",
            make_endpoint(action),
            methods=["POST"],
            operation_id=op,
        )

    @app.get("/api/attempts", operation_id="list_attempts")
    def attempts(u: CurrentUser):
        return [s.attempt() for s in finished if u["role"] != "student" or s.student_id == u["id"]]

    @app.get("/api/sessions/{session_id}/series", operation_id="read_series")
    def series(session_id: str, u: CurrentUser):
        s = sim_of(session_id, u)
        cols = list(zip(*s.samples, strict=True)) if s.samples else [[]] * 11
        names = ["t", "px", "py", "pz", "qx", "qy", "qz", "qw", "fx", "fy", "fz"]
        data = {k: list(map(float, c)) for k, c in zip(names, cols, strict=True)}
        data["force_magnitude"] = [
            math.hypot(a, b, c) for a, b, c in zip(data["fx"], data["fy"], data["fz"], strict=True)
        ]
        return {"attempt": s.attempt(), "samples": data, "events": s.events}

    @app.get("/api/reports/students/{student_id}", operation_id="student_progress")
    def progress(student_id: int, u: CurrentUser):
        name = next(k for k, v in USERS.items() if v["id"] == student_id)
        return {
            "student": public(name),
            "attempts": [s.attempt() for s in finished if s.student_id == student_id],
        }

    @app.get("/api/reports/cohorts/{cohort_id}", operation_id="cohort_report")
    def cohort_report(cohort_id: int, u: CurrentUser):
        students = []
        for name, v in USERS.items():
            if v["role"] != "student":
                continue
            mine = [s for s in finished if s.student_id == v["id"]]
            bands = [s.scores["overall"] for s in mine if s.scores]
            counts = {b: bands.count(b) for b in dict.fromkeys(bands)}
            rank = {"fail": 0, "repair": 1, "pass": 2}
            students.append(
                {
                    "student": public(name),
                    "attempts": len(mine),
                    "finished": len(mine),
                    "last_band": bands[-1] if bands else None,
                    "common_band": max(counts, key=lambda b: (counts[b], -rank[b]))
                    if counts else None,
                    "bands": counts,
                }
            )
        dists = []
        for key, unit in (("fill", "1"), ("voids", "m^3"), ("overfill", "m^3"),
                          ("peak_force", "N")):
            vals = sorted(
                next(i["value"] for i in s.scores["items"] if i["name"] == key)
                for s in finished
                if s.scores
            )
            if vals:
                q = np.percentile(vals, [25, 50, 75]).tolist()
                dists.append(
                    {
                        "name": key,
                        "unit": unit,
                        "count": len(vals),
                        "mean": float(np.mean(vals)),
                        "min": vals[0],
                        "p25": q[0],
                        "median": q[1],
                        "p75": q[2],
                        "max": vals[-1],
                        "values": vals,
                    }
                )
        return {
            "cohort": {"id": cohort_id, "name": "BDS year 2", "lab": "lab", "created_at": 0.0},
            "students": students,
            "scores": dists,
        }

    @app.get("/api/users", operation_id="list_users")
    def users(u: CurrentUser):
        return [public(k) for k in USERS]

    @app.get("/schemas/wire_layouts.json")
    def layouts():
        return JSONResponse(wire.wire_layouts())

    @app.websocket("/api/sessions/{session_id}/frames")
    async def frames(ws: WebSocket, session_id: str, token: str = ""):
        name = tokens.get(token)
        s = sims.get(session_id) or next((x for x in finished if x.sid == session_id), None)
        if not name or not s:
            await ws.close(code=4003)
            return
        await ws.accept()
        await ws.send_bytes(static)
        rate = 4.0 if ws.query_params.get("rate") == "low" else 60.0
        # the hub's flow control: a viewer sending receipts has at most the window in flight
        receipts, receipt = Receipts(), asyncio.Event()
        reader = asyncio.create_task(read_receipts(ws, receipts, receipt))
        in_flight: deque[int] = deque()
        try:
            k, last_q = 0, None
            due = time.monotonic()
            while not reader.done():
                while in_flight and in_flight[0] <= receipts.acked:
                    in_flight.popleft()
                if receipts.acked < 0 or len(in_flight) < FRAME_ACK_WINDOW:
                    data, last_q = s.frame(k % int(rate) == 0, last_q)
                    await ws.send_bytes(data)
                    in_flight.append(s.seq)
                k += 1
                # a deadline schedule keeps the nominal rate (a plain sleep drifts below it);
                # a viewer that fell behind gets the next frame at once, not a burst
                due = max(due + 1 / rate, time.monotonic() - 1 / rate)
                await asyncio.sleep(max(0.0, due - time.monotonic()))
        except (WebSocketDisconnect, RuntimeError):
            return
        finally:
            reader.cancel()

    async def stepper():
        while True:
            for s in list(sims.values()):
                s.step(1 / 60)
            await asyncio.sleep(1 / 60)

    app.mount("/vendor", StaticFiles(directory=WEB / "node_modules"), name="vendor")
    app.mount("/", StaticFiles(directory=WEB, html=True), name="web")
    return app


def main() -> None:
    import uvicorn

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--port", type=int, default=8765)
    ap.add_argument(
        "--bench-particles",
        type=int,
        default=None,
        help="stream a render benchmark's scene of this many particles, all moving",
    )
    args = ap.parse_args()
    app = create_app(args.bench_particles)
    uvicorn.run(app, host="127.0.0.1", port=args.port, log_level="warning")


if __name__ == "__main__":
    main()
