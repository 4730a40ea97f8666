"""Running the project's `mocap` command: what ran, and its error line (never a traceback)."""
from __future__ import annotations

import os
import shlex
import subprocess

TIMEOUT_S = 600  # a long take's first `mocap process` decodes every segment


class MocapFailed(Exception):
    """One line for the user: the command's own error line, or why it could not run."""


def run(mocap: str, args: list[str], status=None) -> str:
    """Run `mocap ARGS`; returns its stdout. Records the command line and the error in `status`
    (the scene's add-on settings) for the panel; raises MocapFailed with one line."""
    cmd = [mocap, *map(str, args)]
    if status is not None:
        status.last_command = shlex.join(cmd)
        status.last_error = ""
    try:
        if not mocap or not os.path.isfile(mocap):
            raise MocapFailed(f"mocap command not found: {mocap or '(empty)'} "
                              "(set its path in the add-on's preferences)")
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S)
        except PermissionError:
            raise MocapFailed(f"mocap command {mocap} is not executable") from None
        except OSError as e:
            raise MocapFailed(f"mocap command {mocap} could not run: {e.strerror or e}") from None
        except subprocess.TimeoutExpired:
            raise MocapFailed(f"{shlex.join(cmd[:2])} ran longer than {TIMEOUT_S} s; stopped") from None
        if done.returncode != 0:
            raise MocapFailed(error_line(done.stderr) or f"{shlex.join(cmd[:2])} failed (exit {done.returncode})")
    except MocapFailed as e:
        if status is not None:
            status.last_error = str(e)
        raise
    if status is not None:
        lines = [ln for ln in done.stdout.splitlines() if ln.strip()]
        status.last_output = lines[-1] if lines else ""
    return done.stdout


def error_line(stderr: str) -> str:
    """The `mocap X: error: ...` line (argparse's usage error too); else the last line."""
    lines = [ln.strip() for ln in stderr.splitlines() if ln.strip()]
    for ln in reversed(lines):
        if ": error: " in ln:
            return ln
    return lines[-1] if lines else ""


def supports(mocap: str, command: str, option: str) -> bool:
    """Does `mocap COMMAND --help` list OPTION? (features that arrive with newer versions)"""
    try:
        done = subprocess.run([mocap, command, "--help"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return option in done.stdout
