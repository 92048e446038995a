"""Bad input to the `fillsim` subcommands: one clear line and a non-zero exit, no traceback.

Each runs the real command in a subprocess and fails before any Warp kernel compiles.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from fillsim.ports import free_port

ENV = {**os.environ, "FILLSIM_ENVIRONMENT": "development", "PYTHONUNBUFFERED": "1"}
ENV.pop("FILLSIM_PASSWORD", None)
TOKEN = "ab" * 16


def fillsim(*args: str, timeout: float = 60, env: dict[str, str] | None = None,
            stdin: str | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "fillsim.cli", *args], capture_output=True,
                          text=True, timeout=timeout, env=env or ENV,
                          input=stdin, stdin=None if stdin is not None else subprocess.DEVNULL)


def refused(proc: subprocess.CompletedProcess[str], rc: int, *words: str) -> str:
    out = proc.stdout + proc.stderr
    assert proc.returncode == rc, out[-3000:]
    assert "Traceback" not in out, out[-3000:]
    for word in words:
        assert word in out, out[-3000:]
    return out


@pytest.fixture
def taken_port():
    """A port something else listens on (as another server would)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield int(s.getsockname()[1])


@pytest.fixture
def unusable_dir(tmp_path: Path) -> str:
    """A folder that cannot be created: its parent is a file."""
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    return str(blocker / "data")


# ------------------------------------------------------------------ ports

@pytest.mark.parametrize("argv", [
    ["demo", "--headless", "--port", "99999"],
    ["demo", "--headless", "--zenoh-port", "-1"],
    ["serve", "--role", "hub", "--port", "65536"],
    ["serve", "--role", "hub", "--port", "0"],
])
def test_ports_outside_1_to_65535_are_refused(argv):
    refused(fillsim(*argv), 2, "a port is a whole number", "65535")


@pytest.mark.parametrize("argv, bad", [
    (["serve", "--role", "hub", "--listen", "notanendpoint"], "notanendpoint"),
    (["serve", "--role", "worker", "--connect", "tcp/10.0.0.2:99999"], "99999"),
    (["client", "--session", "s1", "--token", TOKEN, "--server", "notanendpoint"],
     "notanendpoint"),
    (["client", "--session", "s1", "--token", TOKEN, "--server", "tcp/10.0.0.2"],
     "tcp/10.0.0.2"),
])
def test_malformed_zenoh_endpoints_are_refused_at_once(argv, bad):
    refused(fillsim(*argv), 2, "endpoint", bad)


def test_demo_refuses_an_http_port_in_use(taken_port, tmp_path):
    out = refused(fillsim("demo", "--headless", "--port", str(taken_port),
                          "--data-dir", str(tmp_path / "d")), 1,
                  f"port {taken_port} is in use", "--port")
    assert "401" not in out  # the other server's answer to our login (the QA report)


def test_demo_refuses_a_zenoh_port_in_use(taken_port, tmp_path):
    refused(fillsim("demo", "--headless", "--port", "0", "--zenoh-port", str(taken_port),
                    "--data-dir", str(tmp_path / "d")), 1,
            f"port {taken_port} is in use", "--zenoh-port")


def test_serve_refuses_an_http_port_in_use(taken_port, tmp_path):
    refused(fillsim("serve", "--role", "both", "--port", str(taken_port), "--listen",
                    f"tcp/127.0.0.1:{free_port()}", "--data-dir", str(tmp_path / "d")), 2,
            f"127.0.0.1:{taken_port}", "in use")


def test_serve_refuses_a_zenoh_listen_port_in_use(taken_port, tmp_path):
    refused(fillsim("serve", "--role", "hub", "--port", str(free_port()), "--listen",
                    f"tcp/127.0.0.1:{taken_port}", "--data-dir", str(tmp_path / "d")), 2,
            "fillsim serve: zenoh:", "in use")


# ------------------------------------------------------------------ serve

def serve(tmp_path: Path, *extra: str, env: dict[str, str] | None = None):
    return fillsim("serve", "--role", "both", "--port", str(free_port()), "--listen",
                   f"tcp/127.0.0.1:{free_port()}", "--data-dir", str(tmp_path / "d"), *extra,
                   env=env)


@pytest.mark.parametrize("role", ["both", "worker"])
def test_serve_refuses_an_unknown_warp_device_naming_the_available_ones(tmp_path, role):
    proc = fillsim("serve", "--role", role, "--port", str(free_port()), "--listen",
                   f"tcp/127.0.0.1:{free_port()}", "--data-dir", str(tmp_path / "d"),
                   "--device", "nope")
    refused(proc, 2, "'nope'", "available: cpu")
    assert "hub of lab" not in proc.stdout  # it never started serving


@pytest.mark.parametrize("role", ["both", "worker"])
def test_serve_stops_when_its_worker_cannot_start(tmp_path, unusable_dir, role):
    """Warp's kernel cache cannot be made (its parent is a file): the worker fails after the
    start checks. Neither role goes on serving without it: a hub of role both would answer
    503 to every session start while looking alive to systemd."""
    proc = fillsim("serve", "--role", role, "--port", str(free_port()), "--listen",
                   f"tcp/127.0.0.1:{free_port()}", "--data-dir", str(tmp_path / "d"),
                   env={**ENV, "WARP_CACHE_PATH": unusable_dir}, timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out[-3000:]
    assert "fillsim serve: the worker did not start (see the log above)" in proc.stderr
    assert "Not a directory" in out  # the cause, in the log above that line


@pytest.mark.parametrize("flag, value, accepted", [
    ("--scale", "-1", ">= 0.01 and <= 1000"),
    ("--tick-hz", "0", "> 0 and <= 10000"),
    ("--tick-hz", "nan", "> 0 and <= 10000"),
    ("--substeps", "0", ">= 1"),
    ("--max-sessions", "0", ">= 1"),
])
def test_serve_refuses_bad_tuning_values_at_start(tmp_path, flag, value, accepted):
    refused(serve(tmp_path, flag, value), 2, f"argument {flag}", accepted)


def test_serve_refuses_a_bad_tick_rate_from_the_environment_in_one_line(tmp_path):
    proc = serve(tmp_path, env={**ENV, "FILLSIM_TICK_HZ": "0"})
    refused(proc, 2, "fillsim serve: tick_hz:", "greater than 0")
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_serve_refuses_an_unknown_solver_shape_from_either_place(tmp_path):
    refused(serve(tmp_path, "--solver-shape", "fast"), 2, "argument --solver-shape",
            "invalid choice: 'fast'", "auto", "launches", "blocks")
    proc = serve(tmp_path, env={**ENV, "FILLSIM_SOLVER_SHAPE": "fast"})
    refused(proc, 2, "fillsim serve: solver_shape:", "'auto', 'launches' or 'blocks'")
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_worker_settings_refuse_values_the_worker_would_fail_on_later():
    from fillsim.server.worker.settings import WorkerSettings

    for bad in ({"scale": -1.0}, {"tick_hz": 0.0}, {"substeps": 0}, {"max_sessions": 0},
                {"solver_shape": "fast"},
                {"idle_pause_after_s": 0.0}, {"held_pause_end_after_s": -1.0},
                {"idle_end_after_s": 10.0}):  # shorter than the 60 s idle pause
        with pytest.raises(ValueError, match=next(iter(bad))):
            WorkerSettings(**bad)
    assert WorkerSettings(tick_hz=500.0, scale=0.5).tick_hz == 500.0  # given: kept


def test_the_servers_idle_and_pause_limits_reach_its_worker(monkeypatch):
    """A lab admin's FILLSIM_IDLE_PAUSE_S, FILLSIM_IDLE_END_S and FILLSIM_HELD_PAUSE_END_S
    are what `fillsim serve`'s worker pauses and ends sessions by."""
    import argparse

    from fillsim.server import command

    monkeypatch.setenv("FILLSIM_IDLE_PAUSE_S", "20")
    monkeypatch.setenv("FILLSIM_IDLE_END_S", "120")
    monkeypatch.setenv("FILLSIM_HELD_PAUSE_END_S", "3600")
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    args = parser.parse_args([])
    worker = command._worker_settings(command._settings(args), args)
    assert (worker.idle_pause_after_s, worker.idle_end_after_s,
            worker.held_pause_end_after_s) == (20.0, 120.0, 3600.0)


def test_a_lab_admins_solver_shape_reaches_the_workers_solver(monkeypatch):
    """FILLSIM_SOLVER_SHAPE (or --solver-shape, which wins) is the shape the worker's
    solver steps its scenes in; auto leaves the choice to the solver (scene blocks on
    the CPU for scenes this size)."""
    import argparse

    from fillsim.server import command
    from fillsim.server.worker.exercise_backend import ExerciseLayerBackend
    from fillsim.server.worker.settings import CPU_SCALE
    from fillsim.server.worker.worker import _default_solver

    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    exercise = ExerciseLayerBackend().build("class1_molar", CPU_SCALE).spec

    def shape_of(argv: list[str]) -> tuple[str, bool]:
        args = parser.parse_args(argv)
        settings = command._worker_settings(command._settings(args), args)
        solver = _default_solver("cpu", settings.for_device(False))
        solver.add_scene(exercise)
        return settings.solver_shape, solver.scene_blocks

    assert shape_of([]) == ("auto", True)
    monkeypatch.setenv("FILLSIM_SOLVER_SHAPE", "launches")
    assert shape_of([]) == ("launches", False)
    assert shape_of(["--solver-shape", "blocks"]) == ("blocks", True)


# ------------------------------------------------------------------ bench

def test_bench_refuses_an_unknown_warp_device():
    refused(fillsim("bench", "--device", "nope", "--cases", "paper"), 2,
            "fillsim bench:", "'nope'", "available: cpu")


def test_bench_refuses_blocks_per_scene_it_cannot_use():
    # blocks a scene are a CUDA launch shape: on the CPU, or without --shape blocks, they
    # would be ignored, so they are refused before any kernel compiles
    refused(fillsim("bench", "--device", "cpu", "--cases", "paper", "--shape", "blocks",
                    "--blocks-per-scene", "2"), 2,
            "fillsim bench:", "--blocks-per-scene needs --shape blocks on a CUDA device")
    refused(fillsim("bench", "--device", "cpu", "--cases", "paper", "--blocks-per-scene", "0"),
            2, "--blocks-per-scene", "expected a whole number >= 1, not '0'")


@pytest.mark.parametrize(("flag", "value", "expected"), [
    ("--repeats", "0", "expected a whole number >= 1, not '0'"),
    ("--substeps", "2.5", "expected a whole number >= 1, not '2.5'"),
    ("--warmup-steps", "-1", "expected a whole number >= 0, not '-1'"),
    ("--min-time", "0", "expected seconds > 0 and <= 60, not '0'"),
    ("--min-time", "nan", "expected seconds > 0 and <= 60, not 'nan'"),
])
def test_bench_refuses_timing_settings_that_give_no_figure(flag, value, expected):
    # zero repeats once printed "nan steps/s" for every case after minutes of warm-up
    refused(fillsim("bench", "--device", "cpu", "--cases", "paper", flag, value), 2,
            f"argument {flag}", expected)


def test_bench_refuses_unknown_or_no_cases():
    refused(fillsim("bench", "--device", "cpu", "--cases", "paper,foo"), 2,
            "fillsim bench: unknown cases ['foo']", "choose from paper, 30k")
    refused(fillsim("bench", "--device", "cpu", "--cases", " , "), 2,
            "fillsim bench: no cases given")


def test_bench_refuses_a_record_folder_it_cannot_make_before_timing(unusable_dir):
    # checked first: a record that cannot be written would lose minutes of measurement
    out = refused(fillsim("bench", "--device", "cpu", "--cases", "paper", "--out",
                          unusable_dir), 2, "fillsim bench: cannot make the record's folder",
                  unusable_dir)
    assert "[bench] paper: building" not in out


def test_bench_refuses_cuda_on_a_machine_without_a_gpu():
    import warp as wp

    wp.config.quiet = True
    if wp.is_cuda_available():
        pytest.skip("this machine has a GPU")
    refused(fillsim("bench", "--device", "cuda", "--cases", "paper"), 2,
            "no CUDA device", "available: cpu")


# ------------------------------------------------------------------ client

def client(*extra: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return fillsim("client", "--session", "s1", "--token", TOKEN, "--no-realtime", "--quiet",
                   *extra, timeout=timeout)


def test_client_refuses_a_loop_rate_outside_its_range():
    refused(client("--rate", "-5"), 2, "argument --rate", ">= 10 and <= 10000")


@pytest.mark.parametrize(("flag", "value", "expected"), [
    # once reported as the coupling's K or B (scale and gain multiply them), or not at all
    ("--stiffness", "-5", "expected N/m > 0, not '-5'"),
    ("--damping", "-1", "expected N s/m >= 0, not '-1'"),
    ("--max-force", "0", "expected newtons > 0, not '0'"),
    ("--scale", "0", "expected a scale > 0, not '0'"),
    ("--force-gain", "-1", "expected a gain > 0, not '-1'"),
    ("--watchdog-ms", "0", "expected milliseconds > 0 and <= 1000, not '0'"),
    ("--ramp-in-ms", "-1", "expected milliseconds >= 0 and <= 10000, not '-1'"),
    ("--priority", "500", "expected a whole number >= 1 and <= 99, not '500'"),
    ("--cpu", "-1", "expected a whole number >= 0, not '-1'"),
    ("--anchor", "a,b,c", "expected x,y,z in metres"),
    ("--offset", "1,2,nan", "expected x,y,z in metres"),
])
def test_client_refuses_loop_settings_out_of_range_by_name(flag, value, expected):
    refused(client(flag, value), 2, f"argument {flag}", expected)


def test_client_names_a_missing_zenoh_config_file(tmp_path):
    # zenoh's own error for it read as "never reached a zenoh router"
    missing = str(tmp_path / "lab.json5")
    refused(client("--zenoh-config", missing), 2, "argument --zenoh-config",
            f"no zenoh config file at '{missing}'")


def test_serve_names_a_missing_zenoh_config_file_from_either_place(tmp_path):
    missing = str(tmp_path / "router.json5")
    refused(serve(tmp_path, "--zenoh-config", missing), 2, "argument --zenoh-config",
            f"no zenoh config file at '{missing}'")
    proc = serve(tmp_path, env={**ENV, "FILLSIM_ZENOH_CONFIG_FILE": missing})
    refused(proc, 2, f"fillsim serve: FILLSIM_ZENOH_CONFIG_FILE: no zenoh config file at "
            f"'{missing}'")
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr


@pytest.mark.parametrize(("flag", "value", "expected"), [
    ("--tick-hz", "0", "expected Hz > 0"),
    ("--substeps", "0", "expected a whole number >= 1"),
    ("--max-sessions", "-2", "expected a whole number >= 1"),
    ("--scale", "nan", "expected a scale >= 0.01"),
    ("--connect", "127.0.0.1:7447", "a zenoh endpoint is <protocol>/<address>"),
    ("--config", "/nonexistent/worker.json5", "no zenoh config file at"),
])
def test_fillsim_worker_refuses_bad_settings_as_serve_does(flag, value, expected):
    proc = subprocess.run([sys.executable, "-m", "fillsim.server.worker.run_worker", "--lab",
                           "lab", "--id", "w1", flag, value], capture_output=True, text=True,
                          timeout=60, env=ENV, stdin=subprocess.DEVNULL)
    refused(proc, 2, f"argument {flag}", expected)


@pytest.mark.parametrize("value", ["-1", "nan"])
def test_demo_refuses_seconds_that_are_not_a_length(value):
    refused(fillsim("demo", "--headless", "--seconds", value), 2, "argument --seconds",
            ">= 0")


def test_demo_refuses_an_exercise_it_does_not_have_before_starting_the_server(tmp_path):
    # it once started the server, then failed on the hub's 404 for the assignment
    out = refused(fillsim("demo", "--headless", "--port", "0", "--data-dir", str(tmp_path),
                          "--exercise", "class9"), 2,
                  "argument --exercise: no built-in exercise 'class9'", "class1_molar")
    assert "server |" not in out and not any(tmp_path.iterdir())


def test_client_refuses_negative_seconds():
    refused(client("--seconds", "-1"), 2, "argument --seconds", ">= 0")


def test_client_replay_of_a_missing_file_is_a_device_error(tmp_path):
    missing = str(tmp_path / "nonexistent.csv")
    refused(client("--device", "replay", "--replay", missing), 3, "no recording at", missing)


def test_client_without_a_password_or_terminal_says_so():
    refused(client("--hub", f"http://127.0.0.1:{free_port()}", "--user", "alice"), 2,
            "no password for alice", "FILLSIM_PASSWORD")


def test_client_that_never_reaches_a_router_exits_non_zero():
    # An unreachable router is retried (lab PCs boot before the server) until --seconds;
    # a run that never got an answer is then a failure, not a success.
    proc = client("--server", f"tcp/127.0.0.1:{free_port()}", "--seconds", "1.5")
    refused(proc, 4, "never reached a zenoh router")


# ------------------------------------------------------------------ data folders

def test_demo_with_a_data_folder_it_cannot_create(unusable_dir):
    out = refused(fillsim("demo", "--headless", "--port", "0", "--data-dir", unusable_dir), 1,
                  "cannot create the data folder", unusable_dir)
    assert len(out.strip().splitlines()) == 1, out


def test_admin_with_a_data_folder_it_cannot_create(unusable_dir):
    out = refused(fillsim("admin", "create-admin", "--username", "admin", "--data-dir",
                          unusable_dir, stdin="a-long-password\n"), 1, "fillsim admin:",
                  unusable_dir)
    assert len(out.strip().splitlines()) == 1, out


def test_the_solver_shape_names_agree_everywhere_they_are_spelled():
    """The worker's names are the source; the hub's settings (a Literal for pydantic) and
    the bench (which runs over older solver trees on the GPU hosts) spell them again."""
    import typing

    from fillsim.server.bench.command import SHAPES
    from fillsim.server.settings import Settings
    from fillsim.server.worker.settings import SOLVER_SHAPES

    assert SHAPES == SOLVER_SHAPES
    assert typing.get_args(Settings.model_fields["solver_shape"].annotation) == tuple(SOLVER_SHAPES)
