"""Fill the shared build cache with the solver's compiled libraries, then exit.

``python -m app.prebuild [--timeout-s S]`` runs one solver worker's warm-up
(``app.services.jobs.warm_up``), which starts the background compiles of
``solver.engine.background_build``, and waits until none is left (no library's kernel lock
held in the cache directory, ``solver.engine.build_cache``; the lock files themselves
stay). The image's build runs it, so that a container's workers load these libraries
instead of compiling them (the JIT's object files, ``solver.engine.cached_compile``, go
there too). Exit 0 with the libraries listed on
stdout; 1 when there is no C compiler, no writable cache, or the compiles outlast the timeout.
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import time
from collections.abc import Sequence

from app.worker import THREAD_ENV


def pending(directory: str) -> list[str]:
    """Libraries of ``directory`` whose compile is still running (their lock is held)."""
    from solver.api import library_being_built

    locks = glob.glob(os.path.join(directory, "*.so.lock"))
    return sorted(p for p in locks if library_being_built(p[: -len(".lock")]))


def libraries(directory: str) -> list[str]:
    """Compiled libraries and the JIT's stored object files in ``directory`` (file names)."""
    found = glob.glob(os.path.join(directory, "*.so")) + glob.glob(
        os.path.join(directory, "jit-*.o")
    )
    return sorted(os.path.basename(p) for p in found)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m app.prebuild", description=__doc__)
    parser.add_argument("--timeout-s", type=float, default=3600.0, help="give up after, s")
    args = parser.parse_args(argv)
    for key, value in THREAD_ENV.items():
        os.environ.setdefault(key, value)
    from solver.api import build_cache_directory, jit_available

    if not jit_available():
        print("prebuild: no C compiler (or LOOPBEND_JIT=0): nothing to build", file=sys.stderr)
        return 1
    directory = build_cache_directory()
    if directory is None:
        print("prebuild: the build cache directory is not writable", file=sys.stderr)
        return 1
    from app.services.jobs import warm_up

    started = time.monotonic()
    warm_up()
    warmed = time.monotonic() - started
    deadline = started + args.timeout_s
    while pending(directory):
        if time.monotonic() > deadline:
            print(f"prebuild: still compiling after {args.timeout_s:.0f} s", file=sys.stderr)
            return 1
        time.sleep(0.5)
    built = libraries(directory)
    total = time.monotonic() - started
    print(f"prebuild: warm-up {warmed:.0f} s, compiles done at {total:.0f} s, in {directory}:")
    for name in built:
        print(f"  {name}")
    return 0 if built else 1


if __name__ == "__main__":
    sys.exit(main())
