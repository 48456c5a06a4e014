"""A compiled-library cache shared by every process of this package on the machine.

A library is named after its function and a hash of its C source, the compiler and the
flags (``name-<hash>.so``), so a worker, a second worker, the next start of the service
and the test suite all load the one compiled library instead of each running the
compiler again. One process compiles a given library: it holds ``<library>.lock`` (its
process id inside) while the compiler runs; the others keep running on CasADi's virtual
machine and load the library once it appears. A lock whose process has died is taken
over. Directory: ``LOOPBEND_BUILD_CACHE``, else ``$XDG_CACHE_HOME/loopbend/build`` (default
``~/.cache/loopbend/build``); where it cannot be created, libraries go to the process's
private build directory and are not shared.
"""

from __future__ import annotations

import glob
import hashlib
import os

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


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # exists, another user's
    return True


def try_lock(library: str) -> bool:
    """Take the right to compile ``library``: True if this process now holds its lock (a
    lock left by a dead process is taken over), False if a live process holds it."""
    lock = library + ".lock"
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            if holder_alive(library):
                return False
            try:
                os.unlink(lock)
            except FileNotFoundError:
                pass
            continue
        except OSError:
            return False
        with os.fdopen(fd, "w") as f:
            f.write(str(os.getpid()))
        return True
    return False


def holder_alive(library: str) -> bool:
    """True while a live process holds the lock of ``library``."""
    try:
        with open(library + ".lock") as f:
            text = f.read().strip()
    except FileNotFoundError:
        return False
    except OSError:
        return True
    if not text.isdigit():  # being written this instant
        return True
    return _alive(int(text))


def install(built: str, library: str) -> None:
    """Move the freshly built file into place (atomically), drop the lock, prune old ones."""
    os.replace(built, library)
    release(library)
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


def release(library: str) -> None:
    """Drop the lock of ``library`` (if this process's compiler held it)."""
    try:
        os.unlink(library + ".lock")
    except FileNotFoundError:
        pass
