"""The worker's pure pieces: deadline accounting, pose checks and clamping, contact model,
frame deltas, telemetry sampling. No zenoh, no solver."""

from __future__ import annotations

import numpy as np
import pytest
from fillsim.schemas import wire
from fillsim.server.worker.contact import ContactEstimator
from fillsim.server.worker.frames import FrameDelta, FrameExtras
from fillsim.server.worker.intake import Refusal, check_pose, clamp_pose
from fillsim.server.worker.stats import DeadlineClock, StepTimes
from fillsim.server.worker.telemetry import TelemetryBuffer

TOKEN = bytes(range(16))


def test_deadline_clock_counts_missed_periods_and_never_bursts():
    clock = DeadlineClock(0.001)
    clock.restart(0.0)
    assert clock.finish(0.0004) == (0, pytest.approx(0.0006))  # on time: sleep the rest
    missed, sleep = clock.finish(0.0052)  # deadline 0.002: 3.2 periods late
    assert missed == 4 and sleep == 0.0
    assert clock.deadline == pytest.approx(0.0062)  # re-anchored at now, no backlog
    assert clock.ticks == 2 and clock.missed == 4


def test_step_times_percentiles():
    st = StepTimes(window=100)
    for us in range(1, 201):
        st.add(float(us))
    assert st.percentile(50) == pytest.approx(150.5)  # the last 100 only
    assert st.maximum == 200.0


def test_check_pose_reasons_and_owner():
    good = wire.encode_pose(3, 9, TOKEN, (0, 0, 0), (0, 0, 0, 1))
    assert isinstance(check_pose(good, TOKEN), wire.Pose)
    r = check_pose(good, bytes(16))
    assert isinstance(r, Refusal) and r.reason == "bad_token" and not r.owner
    nan = wire.encode_pose(4, 9, TOKEN, (np.nan, 0, 0), (0, 0, 0, 1))
    r = check_pose(nan, TOKEN)
    assert r.reason == "non_finite" and r.owner and r.seq == 4
    r = check_pose(wire.encode_pose(4, 9, bytes(16), (np.nan, 0, 0), (0, 0, 0, 1)), TOKEN)
    assert r.reason == "non_finite" and not r.owner and r.seq is None
    assert check_pose(good[:20], TOKEN).reason == "truncated"


def test_clamp_pose_limits_translation_and_rotation():
    p0, q0 = np.zeros(3), np.array([0, 0, 0, 1.0])
    pos, quat, clamped = clamp_pose(p0, q0, np.array([0.01, 0, 0]), q0, 5e-4, 0.02)
    assert clamped and np.allclose(pos, [5e-4, 0, 0])
    pos, quat, clamped = clamp_pose(p0, q0, np.array([1e-4, 0, 0]), q0, 5e-4, 0.02)
    assert not clamped and np.allclose(pos, [1e-4, 0, 0])
    half = np.pi / 4  # 90 degrees about z
    q1 = np.array([0, 0, np.sin(half), np.cos(half)])
    _, quat, clamped = clamp_pose(p0, q0, p0, q1, 5e-4, 0.02)
    angle = 2 * np.arccos(min(abs(float(np.dot(quat, q0))), 1.0))
    assert clamped and angle == pytest.approx(0.02, rel=1e-3)
    assert np.linalg.norm(quat) == pytest.approx(1.0, abs=1e-6)


def test_contact_estimator_learns_stiffness_along_the_normal():
    est = ContactEstimator(prior_stiffness=1000.0)
    out = est.update(np.zeros(3), np.zeros(3))
    assert out.penetration == 0.0 and not np.any(out.normal)
    k_true = 3000.0
    for i in range(1, 60):
        depth = i * 1e-5  # tool going down (-z) into material that pushes up (+z)
        c = est.update(np.array([0, 0, k_true * depth]), np.array([0, 0, -depth]))
    assert np.allclose(c.normal, [0, 0, 1])
    assert c.stiffness == pytest.approx(k_true, rel=0.02)
    assert c.stiffness * c.penetration == pytest.approx(k_true * 59e-5, rel=1e-6)


def test_frame_delta_sends_only_changes_and_keyframes_every_second():
    lo, hi = np.zeros(3, np.float32), np.ones(3, np.float32) * 0.01
    fd = FrameDelta(lo, hi, keyframe_every_s=1.0)
    pos = np.full((6, 3), 0.005, np.float32)
    kinds = np.array([2, 1, 1, 0, 1, 3], np.int32)  # wall, 3 filling, empty, tool
    tags = np.array([0, 1, 1, 0, 2, 0], np.int32)
    extras = FrameExtras(0.0, np.zeros(3), np.array([0, 0, 0, 1.0]), np.zeros(3))
    first = wire.decode_frame(fd.encode(pos, kinds, tags, None, extras, wall_now=0.0))
    assert first.flags & wire.FRAME_KEYFRAME and first.indices.tolist() == [1, 2, 4]
    assert first.n_slots == 5 and first.state.tolist() == [1, 1, 2]
    same = wire.decode_frame(fd.encode(pos, kinds, tags, None, extras, wall_now=0.1))
    assert not same.flags & wire.FRAME_KEYFRAME and len(same.indices) == 0
    pos2 = pos.copy()
    pos2[2] += 0.001
    cured = np.zeros(6, bool)
    cured[4] = True
    moved = wire.decode_frame(fd.encode(pos2, kinds, tags, cured, extras, wall_now=0.2))
    assert moved.indices.tolist() == [2, 4]
    assert moved.state.tolist() == [1, 2 | wire.FRAME_STATE_CURED]
    key = wire.decode_frame(fd.encode(pos2, kinds, tags, cured, extras, wall_now=1.05))
    assert key.flags & wire.FRAME_KEYFRAME and key.indices.tolist() == [1, 2, 4]


def test_telemetry_samples_at_100_hz_of_simulated_time():
    tb = TelemetryBuffer("s1", sample_hz=100.0, batch_s=0.1)
    for k in range(1000):  # 1 s at 1 kHz
        tb.offer(k * 1e-3, (0, 0, 0), (0, 0, 0, 1), (0, 0, 1.0))
    assert tb.due(0.0) is False  # the first call starts the batch clock
    assert tb.due(0.2)
    batch = tb.flush(0.2)
    assert len(batch.samples) == 100
    assert tb.force_log().shape == (100, 4)


def test_telemetry_force_is_the_mean_over_the_ticks_of_its_window():
    tb = TelemetryBuffer("s1", sample_hz=100.0, batch_s=0.1)
    made = []
    for k in range(30):  # 1 kHz ticks; one in ten spikes to 10 N
        f = (0.0, 0.0, 10.0 if k % 10 == 5 else 0.0)
        out = tb.offer(k * 1e-3, (0, 0, 0), (0, 0, 0, 1), f)
        if out is not None:
            made.append((k, out))
    assert [k for k, _ in made] == [0, 10, 20]
    assert made[0][1] == (0.0, 0.0, 0.0)  # the first tick alone
    assert made[1][1] == pytest.approx((0.0, 0.0, 1.0))  # ticks 1..10 hold one spike
    assert made[2][1] == pytest.approx((0.0, 0.0, 1.0))
    np.testing.assert_allclose(tb.force_log()[:, 3], [0.0, 1.0, 1.0])
    tb.reset()
    assert tb.offer(0.0, (0, 0, 0), (0, 0, 0, 1), (0.0, 0.0, 2.0)) == (0.0, 0.0, 2.0)
