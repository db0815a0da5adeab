"""Open a run's recording in the Rerun viewer (``tdem view OUT_DIR``).

The viewer is the ``rerun`` executable that the rerun-sdk wheel ships (``rerun_cli/rerun``, or the
path in ``RERUN_CLI_PATH`` as the wheel's own launcher honours it); the ``rerun`` script on PATH is
the fallback.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Callable, Sequence

RECORDING_NAME = "recording.rrd"


class ViewerError(RuntimeError):
    """No recording to open, or no viewer to open it with."""


def rerun_executable() -> str:
    """Path of the Rerun viewer executable of the installed rerun-sdk."""
    override = os.environ.get("RERUN_CLI_PATH")
    if override:
        return override
    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).with_name("rerun.exe" if sys.platform.startswith("win") else "rerun")
        if exe.is_file():
            return str(exe)
    except ImportError:
        pass
    found = shutil.which("rerun")
    if found:
        return found
    raise ViewerError("the Rerun viewer is not installed: install rerun-sdk (pip install rerun-sdk)")


def recording_path(out_dir: str | os.PathLike) -> Path:
    """``OUT_DIR/recording.rrd``; ViewerError naming what is missing."""
    out = Path(out_dir)
    if not out.is_dir():
        raise ViewerError(f"{out}: no such output folder (give the folder a `tdem run --out` wrote)")
    path = out / RECORDING_NAME
    if not path.is_file():
        part = path.with_name(path.name + ".part")
        hint = (f"; {part.name} exists, so the run is still going or was killed"
                if part.exists() else "; was the run made with --no-recording?")
        raise ViewerError(f"{path}: no recording in this folder{hint}")
    return path


def viewer_command(out_dir: str | os.PathLike) -> list[str]:
    """The command that opens OUT_DIR's recording in the viewer."""
    return [rerun_executable(), str(recording_path(out_dir))]


def open_viewer(out_dir: str | os.PathLike,
                launcher: Callable[[Sequence[str]], int] | None = None) -> int:
    """Run the viewer on OUT_DIR's recording until it is closed; returns its exit status.
    ``launcher`` replaces ``subprocess.call`` (tests)."""
    cmd = viewer_command(out_dir)
    return int((launcher or subprocess.call)(cmd) or 0)
