"""A compiled-library cache shared by every process of this package on the machine.

A library is named after its function and a hash of its C source, the compiler and the
flags (``name-<hash>.so``), so a worker, a second worker, the next start of the service
and the test suite all load the one compiled library instead of each running the
compiler again. One process compiles a given library: it holds a kernel lock (``flock``,
through ``filelock``) on ``<library>.lock`` while its compiler runs; the others keep running
on CasADi's virtual machine and load the library once it appears. The kernel drops the
lock when its holder dies, however it dies, so a waiting process takes the build over.
Directory: ``LOOPBEND_BUILD_CACHE``, else ``$XDG_CACHE_HOME/loopbend/build`` (default
``~/.cache/loopbend/build``); where it cannot be created, libraries go to the process's
private build directory and are not shared.
"""

from __future__ import annotations

import glob
import hashlib
import os

from filelock import FileLock, Timeout

CACHE_ENV = "LOOPBEND_BUILD_CACHE"
"""Environment variable naming the shared build directory."""
KEEP_PER_NAME = 4
"""Libraries kept per function name (older source versions are removed)."""


def cache_directory() -> str | None:
    """The shared build directory (created if needed), or None where it cannot be."""
    path = os.environ.get(CACHE_ENV)
    if not path:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        path = os.path.join(base, "loopbend", "build")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return None
    return path if os.access(path, os.W_OK) else None


def library_path(directory: str, name: str, source: bytes, command: list[str]) -> str:
    """Where the library of ``name`` built from ``source`` by ``command`` lives."""
    import casadi as ca  # here: the compiler process imports this module, not CasADi

    digest = hashlib.sha256()
    for part in (source, "\0".join(command).encode(), ca.__version__.encode()):
        digest.update(part)
        digest.update(b"\0")
    return os.path.join(directory, f"{name}-{digest.hexdigest()[:20]}.so")


def _file_lock(library: str) -> FileLock:
    # thread_local=False: the thread that waits for the compiler releases it
    return FileLock(library + ".lock", timeout=0, thread_local=False)


def try_lock(library: str) -> FileLock | None:
    """Take the right to compile ``library``: the held lock (release it with
    :func:`release` once the build has ended), or None if another process holds it (or the
    lock file cannot be made)."""
    lock = _file_lock(library)
    try:
        lock.acquire()
    except (Timeout, OSError):
        return None
    return lock


def holder_alive(library: str) -> bool:
    """True while a live process holds the lock of ``library``."""
    probe = _file_lock(library)
    try:
        probe.acquire()
    except Timeout:
        return True
    except OSError:
        return False
    probe.release()
    return False


def install(built: str, library: str) -> None:
    """Move the freshly built file into place (atomically) and prune old ones."""
    os.replace(built, library)
    name = os.path.basename(library).rsplit("-", 1)[0]
    others = sorted(
        glob.glob(os.path.join(os.path.dirname(library), f"{glob.escape(name)}-*.so")),
        key=os.path.getmtime,
        reverse=True,
    )
    for old in others[KEEP_PER_NAME:]:
        try:
            os.unlink(old)
        except OSError:
            pass


def release(lock: FileLock | None) -> None:
    """Drop a lock taken by :func:`try_lock` (None: nothing to drop)."""
    if lock is not None:
        lock.release(force=True)
