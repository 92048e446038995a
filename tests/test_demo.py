"""`fillsim demo --headless --seconds N`: the whole system on this machine, scores printed."""

import os
import subprocess
import sys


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
    assert "report.html?student=" in out
    # --seconds is the student's wall-clock time; the demo says the filling was cut short
    assert "stopped the simulated student after 12 s" in out
    # the attempt and its scores are in the SQLite file of the data folder
    assert (tmp_path / "demo" / "fillsim.sqlite3").exists()
