"""Fixtures of the worker tests (helpers in worker_testkit.py); skipped until the solver and
the exercise layer are importable."""

from __future__ import annotations

import json
import secrets
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from fillsim.schemas import keys, wire
from fillsim.schemas.control import SessionEvent, StartSession, TelemetryBatch
from worker_testkit import (
    EXERCISE,
    LAB,
    Channel,
    Driver,
    layers_ready,
    make_worker,
)

from fillsim.ports import free_port
from fillsim.zenoh_session import open_session


def pytest_collection_modifyitems(config, items):
    reason = layers_ready()
    if reason is None:
        return
    for item in items:
        if "tests/worker" in str(item.fspath):
            item.add_marker(pytest.mark.skip(reason=reason))


@pytest.fixture(scope="session")
def endpoint() -> Iterator[str]:
    ep = f"tcp/127.0.0.1:{free_port()}"
    router = open_session("router", listen=[ep])
    yield ep
    router.close()


@pytest.fixture(scope="session")
def hub_z(endpoint):
    z = open_session("client", connect=[endpoint])
    yield z
    z.close()


@pytest.fixture(scope="module")
def worker(endpoint):
    w, z = make_worker(endpoint, f"w{secrets.token_hex(3)}")
    yield w
    w.close()
    z.close()


@pytest.fixture()
def client(worker, hub_z):
    from fillsim.server.worker import WorkerClient

    return WorkerClient(hub_z, LAB, worker.worker_id)


@pytest.fixture()
def open_driver(hub_z):
    """start(client, sid) -> Driver: subscribes the session's keys, then starts it."""
    made: list[Driver] = []

    def start(client, sid: str | None = None, **req) -> Driver:
        sid = sid or f"s-{secrets.token_hex(4)}"
        ch = Channel()

        def on(channel: str, decode: Callable, sink: Callable) -> object:
            def cb(sample) -> None:
                item = decode(sample.payload.to_bytes())
                with ch.lock:
                    sink(item)
            return hub_z.declare_subscriber(keys.session_key(LAB, sid, channel), cb)

        ch.subs += [
            on("force", wire.decode_force, lambda f: ch.forces.put((time.monotonic_ns(), f))),
            on("frame", wire.decode_frame, ch.frames.append),
            on("event", lambda b: SessionEvent.model_validate(json.loads(b)), ch.events.append),
            on("telemetry", lambda b: TelemetryBatch.model_validate(json.loads(b)),
               ch.telemetry.append),
        ]
        token = secrets.token_bytes(16)
        pub = hub_z.declare_publisher(keys.session_key(LAB, sid, "pose"))
        time.sleep(0.3)  # let the subscriptions reach the router before the first event
        reply = client.start(StartSession(session_id=sid, lab=LAB, exercise=EXERCISE,
                                          student="student1", token_hex=token.hex(), **req))
        assert reply.ok, reply.error
        d = Driver(sid, token, pub, ch, np.asarray(reply.data["tool_position"], np.float32),
                   facts=reply.data)
        made.append(d)
        return d

    yield start
    for d in made:
        d.ch.close()
        d.pub.undeclare()
