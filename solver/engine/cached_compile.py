"""CasADi JIT's compile step with the object file kept in the shared build cache.

CasADi's shell compiler runs ``<compiler> <flags> -fPIC -c SRC.c -o OBJ.o`` and then links
``OBJ.o`` into a library. Given as that compiler, ``python cached_compile.py CACHE_DIR gcc``
copies an object compiled before from the same source by the same compiler (path, size,
modification time) with the same flags (``jit-<sha256>.o`` in ``CACHE_DIR``), else runs the
compiler and stores its object there. So a worker, the next start and a container whose
image ran the warm-up link the stored objects instead of compiling again; the machine code
is the compiler's own, so the numbers are the same. Any other call is passed through.
Standard library only: it runs as a script, without the package.
"""

from __future__ import annotations

import glob
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile

KEEP_OBJECTS = 64
"""Objects kept in the cache (the oldest go first)."""


def object_key(compiler: str, flags: list[str], source: bytes) -> str | None:
    """Hex SHA-256 naming the object of ``source`` compiled by ``compiler`` with ``flags``
    (None when the compiler is not on the path)."""
    path = shutil.which(compiler)
    if path is None:
        return None
    real = os.path.realpath(path)
    stat = os.stat(real)
    digest = hashlib.sha256()
    for part in (real, str(stat.st_size), str(stat.st_mtime_ns), *flags):
        digest.update(part.encode() + b"\0")
    digest.update(source)
    return digest.hexdigest()


def _prune(cache: str) -> None:
    objects = sorted(glob.glob(os.path.join(cache, "jit-*.o")), key=os.path.getmtime, reverse=True)
    for old in objects[KEEP_OBJECTS:]:
        try:
            os.unlink(old)
        except OSError:
            pass


def compile_cached(cache: str, compiler: str, args: list[str]) -> int:
    """Run ``compiler args`` (exit status), through the cache when it is one source's
    ``-c ... -o OBJ`` compile."""
    sources = [a for a in args if a.endswith(".c")]
    if "-c" not in args or "-o" not in args or len(sources) != 1:
        return subprocess.call([compiler, *args])
    after = args.index("-o") + 1
    output = args[after] if after < len(args) else ""
    flags = [a for a in args if a not in (sources[0], output)]
    try:
        with open(sources[0], "rb") as f:
            key = object_key(compiler, flags, f.read())
    except OSError:
        key = None
    if key is None or not output:
        return subprocess.call([compiler, *args])
    stored = os.path.join(cache, f"jit-{key[:24]}.o")
    try:
        shutil.copyfile(stored, output)  # read only: an image's cache stays unchanged
        return 0
    except OSError:
        pass  # not stored yet (or unreadable): compile
    status = subprocess.call([compiler, *args])
    if status == 0:
        try:
            fd, part = tempfile.mkstemp(dir=cache, prefix="jit-", suffix=".part")
            os.close(fd)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(part, 0o666 & ~umask)  # as the libraries beside it, not mkstemp's 0600
            shutil.copyfile(output, part)
            os.replace(part, stored)  # atomic: a reader sees the whole object or none
            _prune(cache)
        except OSError:
            pass  # a cache that cannot be written costs the next start a compile only
    return status


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print("usage: cached_compile.py CACHE_DIR COMPILER ARGS...", file=sys.stderr)
        return 2
    return compile_cached(argv[0], argv[1], argv[2:])


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
