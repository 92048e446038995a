"""Checking a Warp device named on the command line before anything starts.

Warp's own refusal (`Invalid device identifier`, or a RuntimeError for `cuda` without a
GPU) comes late, from a thread or a traceback; this names the devices there are instead.
"""

from __future__ import annotations


def quiet_warp() -> None:
    """Warp's start-up and module-load lines off (warnings stay): `quiet` for Warp before
    1.19, `log_level` from 1.19 on, which ignores `quiet`."""
    import warp as wp

    wp.config.quiet = True
    if hasattr(wp, "LOG_WARNING"):
        wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)


def available_devices() -> list[str]:
    """Warp's device aliases on this machine, e.g. ['cpu', 'cuda:0']."""
    import warp as wp

    quiet_warp()
    wp.init()
    return [str(d.alias) for d in wp.get_devices()]


def check_device(name: str) -> str:
    """`name` if Warp has that device here; ValueError naming the available ones if not.

    Asking Warp only about listed names keeps its native CUDA errors off the terminal.
    """
    devices = available_devices()
    has_cuda = any(d.startswith("cuda") for d in devices)
    if name in devices or (name == "cuda" and has_cuda):
        return name
    why = "" if has_cuda else " (no CUDA device was found)"
    raise ValueError(f"Warp has no device {name!r} here{why}; available: "
                     f"{', '.join(devices)}")
