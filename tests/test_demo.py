"""`fillsim demo --headless --seconds N`: the whole system on this machine, scores printed."""

import os
import re
import subprocess
import sys

from fillsim.demo import _print_scores


def test_headless_demo_runs_an_attempt_and_prints_scores(tmp_path):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.run(
        [sys.executable, "-m", "fillsim.cli", "demo", "--headless", "--seconds", "12",
         "--port", "0", "--data-dir", str(tmp_path / "demo")],
        capture_output=True, text=True, timeout=900, env=env,
    )
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-4000:]
    assert "live view       http://127.0.0.1:" in out
    assert "tutor dashboard http://127.0.0.1:" in out
    assert "scores of the attempt:" in out
    assert "fill_fraction" in out and "wall_adaptation" in out and "overall" in out
    assert re.search(r"fill_fraction +[0-9.e+]+ %", out), out[-2000:]
    assert "report.html?student=" in out
    # --seconds is the student's wall-clock time; the demo says the filling was cut short
    assert "stopped the simulated student after 12 s" in out
    # the attempt and its scores are in the SQLite file of the data folder
    assert (tmp_path / "demo" / "fillsim.sqlite3").exists()


def test_printed_scores_read_fractions_in_per_cent_and_counts_as_counts(capsys):
    _print_scores({"data": {"overall": "fail", "items": [
        {"name": "fill_fraction", "value": 0.33, "unit": "1", "band": "fail",
         "criterion": "FDI 2.3"},
        {"name": "overfill_fraction", "value": 1.2, "unit": "fraction", "band": "fail",
         "criterion": "FDI 2.3"},
        {"name": "excessive_force_events", "value": 3, "unit": "count", "band": "pass",
         "criterion": "technique"},
    ]}})
    lines = {ln.split()[0]: ln.split()[1:3] for ln in capsys.readouterr().out.splitlines()[1:]}
    assert lines["fill_fraction"] == ["33", "%"]
    assert lines["overfill_fraction"] == ["120", "%"]
    assert lines["excessive_force_events"] == ["3", "count"]
    assert lines["overall"] == ["fail"]
