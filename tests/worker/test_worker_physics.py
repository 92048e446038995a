"""The FORCE's contact model while the tool presses into real material, and a blowup that
fails one session while the other goes on."""

from __future__ import annotations

import numpy as np
import pytest
from fillsim.schemas.control import SessionCommand, SessionStatus
from fillsim.server.exercise.force_excursions import CONTROL_SAMPLES
from worker_testkit import wait_for


def test_pressing_into_material_gives_a_consistent_contact_model(client, open_driver):
    d = open_driver(client)
    reply = client.command(SessionCommand(session_id=d.sid, action="dispense"))
    assert reply.ok, reply.error
    top = d.start_position
    tip = np.asarray(d.facts["dispenser_tip"], np.float32)  # where the increment went
    forces = []
    # Straight down from the park position to just below the dispenser tip, 1 mm per 40 poses.
    path = np.linspace(top, tip - np.array([0, 0, 0.0005], np.float32), 160)
    for p in path:
        seq, _ = d.send(position=p)
        forces.append(d.force_for(seq))
    for _ in range(40):  # hold: let the proxy catch up and the material respond
        seq, _ = d.send(position=path[-1])
        forces.append(d.force_for(seq))
    mags = np.array([np.linalg.norm(f.force) for f in forces])
    assert mags.max() > 1e-3, "the tool never touched the increment"
    touching = [f for f, m in zip(forces, mags, strict=True) if m > 1e-3]
    for f in touching:
        assert abs(np.linalg.norm(f.contact_normal) - 1.0) < 1e-4
        assert f.stiffness > 0.0 and f.penetration > 0.0
        # the local model reproduces the normal force the solver computed
        np.testing.assert_allclose(f.stiffness * f.penetration, np.linalg.norm(f.force),
                                   rtol=1e-3)
        np.testing.assert_allclose(f.contact_normal, f.force / np.linalg.norm(f.force),
                                   atol=1e-4)
    strongest = forces[int(mags.argmax())]
    assert strongest.contact_normal[2] > 0.0  # material below pushes the tool up
    limit = d.facts["excessive_force_n"]
    print(f"\npeak force {mags.max():.3f} N, excessive above {limit:.3f} N, "
          f"stiffness {strongest.stiffness:.0f} N/m")
    # Events and the HUD's gauge are judged on the trailing 50 ms mean of the worker's own
    # 10 ms telemetry samples (force_excursions). Recomputed from those samples, not from
    # the poses: the worker steps once per tick whether a pose came or not, so a pose is
    # one tick only on a host where the round trip outlasts the step (it failed on one
    # where it did not).
    wait_for(lambda: "excessive_force" in d.ch.event_kinds())
    last_frame_t = max(f.sim_time for f in d.ch.frames)
    wait_for(lambda: max((x.t for b in d.ch.telemetry for x in b.samples), default=0.0)
             >= last_frame_t - 0.02)
    samples = np.array([x.force for b in d.ch.telemetry for x in b.samples], np.float64)
    padded = np.vstack([np.zeros((CONTROL_SAMPLES - 1, 3)), samples])  # as the counter starts
    trailing = np.linalg.norm(np.array([padded[k:k + CONTROL_SAMPLES].sum(0) / CONTROL_SAMPLES
                                        for k in range(len(samples))]), axis=1)
    assert trailing.max() > 1.5 * limit, "the press was meant to go over the force limit"
    # the frames show that judged force, never one tick's peak above it
    shown = [float(np.linalg.norm(f.tool_force)) for f in d.ch.frames]
    print(f"raw peak {mags.max():.2f} N, judged peak {trailing.max():.2f} N, "
          f"shown peak {max(shown):.2f} N")
    assert max(shown) <= trailing.max() * (1 + 1e-4) + 1e-4
    assert max(shown) >= 0.8 * trailing.max()  # a 60 Hz frame catches the 50 ms mean's top
    free = [f for f, m in zip(forces, mags, strict=True) if m <= 1e-3]
    assert all(f.penetration == 0.0 and not np.any(f.contact_normal) for f in free)


def test_blowup_fails_one_session_and_spares_the_other(worker, client, open_driver):
    a = open_driver(client)
    b = open_driver(client)
    assert client.command(SessionCommand(session_id=a.sid, action="dispense")).ok
    live = worker.loop.sessions[a.sid]

    def poison():
        filling = np.flatnonzero(live.view.read()[0].kinds == 1)
        nan = np.float32(np.nan)  # NaN gains: the next step's forces are NaN
        live.view.set_particle_properties(0, filling, k_pressure=nan, viscosity=nan,
                                          k_adhesion=nan)
        return len(filling)

    assert worker.loop.submit(poison, timeout=10.0) > 0
    wait_for(lambda: client.stats(a.sid)[0].status is SessionStatus.FAILED, timeout=10.0)
    wait_for(lambda: "failed" in a.ch.event_kinds())
    t_b = client.stats(b.sid)[0].sim_time
    wait_for(lambda: client.stats(b.sid)[0].sim_time > t_b + 0.01)
    assert client.stats(b.sid)[0].status is SessionStatus.RUNNING
    seq, _ = b.send()
    assert np.all(np.isfinite(b.force_for(seq).force))


def test_the_scene_states_the_clinical_force_band_it_scores(client, open_driver):
    """The live view's gauge band and the report's force plot come from the scene: the
    material's clinical condensation pressure on the scene's own tool face, whose top is
    the limit excessive-force events are counted against."""
    d = open_driver(client)
    low, high = d.facts["force_range_n"]
    assert high == d.facts["excessive_force_n"] > 0.0
    # box_practice's flowable composite: 0.05-0.5 MPa [Rosentritt2014, lower end], one face
    assert low / high == pytest.approx(0.05 / 0.5)
    wait_for(lambda: "started" in d.ch.event_kinds())
    started = next(e for e in d.ch.events if e.kind == "started")
    assert started.data["force_range_n"] == [low, high]  # kept with the attempt
    assert started.data["excessive_force_n"] == high
