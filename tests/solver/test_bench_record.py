"""`fillsim bench` writes the record issue 2 names (device, warp_version, commit, date and
one row per case with the same-run ratio to Warp's example) and prints its table. A short
run: nothing here is timed or compared with a target."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest


@pytest.fixture(scope="module")
def bench_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "FILLSIM_COMMIT": "test-commit"}
    proc = subprocess.run(
        [sys.executable, "-m", "fillsim.cli", "bench", "--device",
         os.environ.get("FILLSIM_SOLVER_DEVICE", "cpu"),
         "--cases", "paper,batch8", "--warmup-steps", "20", "--repeats", "3",
         "--min-time", "0.01", "--settle-s", "0", "--out", str(out)],
        capture_output=True, text=True, timeout=900, env=env)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    records = list(out.glob("bench-*.json"))
    assert len(records) == 1, records
    return proc.stdout, json.loads(records[0].read_text())


def test_the_record_has_the_fields_the_issue_names(bench_run):
    _, record = bench_run
    assert record["device"] and record["warp_version"].count(".") == 2
    assert record["commit"] == "test-commit"  # FILLSIM_COMMIT, else git rev-parse HEAD
    assert record["date"].endswith("+00:00")
    assert record["host"]["logical_cpus"] >= 1 and record["host"]["cpu"]
    paper, batch8 = record["cases"]
    assert (paper["case"], paper["scenes"], batch8["case"], batch8["scenes"]) == \
        ("paper", 1, "batch8", 8)
    # the paper scene of the issue: ~1 400 wall, 42 tool, ~1 600 filling particles
    assert 2800 <= paper["particles"] <= 3200 and batch8["particles"] == paper["particles"]
    for row in (paper, batch8):
        assert row["steps_per_s"] > 0


def test_each_single_scene_case_has_warp_s_example_and_the_ratio(bench_run):
    stdout, record = bench_run
    paper, batch8 = record["cases"]
    assert paper["reference_steps_per_s"] > 0
    assert paper["ratio"] == pytest.approx(paper["steps_per_s"] / paper["reference_steps_per_s"],
                                           rel=2e-3)  # both rounded in the record
    assert batch8["reference_steps_per_s"] is None and batch8["ratio"] is None
    # the printed table says the same
    row = next(ln.split() for ln in stdout.splitlines() if ln.startswith("paper "))
    assert int(row[1]) == paper["particles"] and float(row[5]) == round(paper["ratio"], 2)
    assert "record: " in stdout


def test_a_cpu_record_says_which_host_threads_the_timed_steps_ran_on(bench_run):
    # the CPU solver picks one host thread or all by timing both: a ratio is only read
    # right with the widths its timed steps used
    _, record = bench_run
    assert record["settle_s"] == 0.0
    for row in record["cases"]:
        at = row["steps_at_host_threads"]
        if record["device"] != "CPU" or row["host_threads"] == 1:
            assert at is None and row["host_threads_settled"] is None
            continue
        assert set(at) == {str(row["host_threads"]), "1"}
        assert sum(at.values()) >= 3  # at least a call a timed sample
        assert row["host_threads_settled"] is False  # no time was given to settle


def test_tile_lanes_past_a_word_are_refused_before_the_run():
    # the solver places a round's bonds with a bit a lane of a 32-bit word
    proc = subprocess.run(
        [sys.executable, "-m", "fillsim.cli", "bench", "--device", "cpu", "--cases", "paper",
         "--tile-lanes", "64"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "--tile-lanes: expected a whole number >= 1 and <= 32, not '64'" in proc.stderr
    assert "Traceback" not in proc.stderr
