"""An older copy of server/solver importable beside this checkout's, for the CPU A/B scripts.

`git archive <commit> server | tar -x -C .basesrv` gives .basesrv/server/solver; the copy is
imported as the package `solver_old` from a temporary folder, so both versions' Warp
modules compile and run in one process.
"""

from __future__ import annotations

import importlib
import shutil
import sys
import tempfile
from pathlib import Path
from types import ModuleType


def old_and_new(old_dir: Path) -> dict[str, ModuleType]:
    """{"solver_old": the copy in old_dir, "fillsim.server.solver": this checkout's}."""
    tmp = Path(tempfile.mkdtemp())
    shutil.copytree(old_dir, tmp / "solver_old")
    sys.path.insert(0, str(tmp))
    return {name: importlib.import_module(name)
            for name in ("solver_old", "fillsim.server.solver")}
