"""Children of `fillsim demo` stop with it, even when it is killed with SIGKILL (no
handler of the demo runs then): the kernel sends them SIGTERM when their parent dies."""

from __future__ import annotations

import ctypes
import os
import signal
import sys

# The demo sets it to its own pid in the environment of the processes it starts.
ENV_VAR = "FILLSIM_STOP_WITH_PARENT"
_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def child_env(env: dict[str, str]) -> dict[str, str]:
    """`env` for a child that must stop when this process dies."""
    return {**env, ENV_VAR: str(os.getpid())}


def stop_with_parent() -> None:
    """Ask the kernel for SIGTERM when the parent named in ENV_VAR dies (Linux; a no-op
    elsewhere or when not started by the demo). SIGTERM takes each command's clean stop."""
    parent = os.environ.pop(ENV_VAR, None)  # not inherited by this process's own children
    if not parent or not sys.platform.startswith("linux"):
        return
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
        return  # unsupported here: the demo's own handlers still stop us on SIGTERM/SIGINT
    if os.getppid() != int(parent):  # the parent died before the request took hold
        os.kill(os.getpid(), signal.SIGTERM)
