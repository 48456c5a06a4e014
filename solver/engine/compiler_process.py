"""Runs the C compiler of a background build, and ends it when the process that asked dies.

``python -m solver.engine.compiler_process PARENT_PID [--install BUILT LIBRARY] COMMAND...``:
``COMMAND`` (the compiler line) runs at the lowest CPU priority in a process group of its
own; this process waits for it and exits with its code. With ``--install``, a successful
build ``BUILT`` is moved to ``LIBRARY`` of the shared cache (``solver.engine.build_cache``) and
in every case no partial file is left (the cache's lock is the asking process's: it drops it
when this process ends, and the kernel does if it dies).
When ``PARENT_PID`` (the solver process that asked for the build) dies, even by SIGKILL,
this process is told (Linux ``prctl`` death signal) and kills the whole group, the
compiler's own children (``cc1``, ``as``) included, so that a worker killed on a timeout
or at shutdown leaves no compiler running.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys

from solver.engine import build_cache

_PR_SET_PDEATHSIG = 1


def main(argv: list[str]) -> int:
    """Run ``argv[1:]`` for parent ``argv[0]``; return the compiler's exit code."""
    parent, command = int(argv[0]), argv[1:]
    built = library = None
    if command[:1] == ["--install"]:
        built, library, command = command[1], command[2], command[3:]

    def clean_up() -> None:
        if library is not None and built is not None and os.path.exists(built):
            os.unlink(built)

    os.nice(19)
    child = subprocess.Popen(
        command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )

    def stop(*_: object) -> None:
        try:
            os.killpg(child.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        clean_up()
        os._exit(1)

    signal.signal(signal.SIGTERM, stop)
    try:
        ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        pass  # not Linux: the compiler finishes on its own
    if os.getppid() != parent:  # the parent died before the death signal was armed
        stop()
    code = child.wait()
    if code == 0 and library is not None and built is not None:
        try:
            build_cache.install(built, library)
        except OSError:
            code = 1
    clean_up()
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
