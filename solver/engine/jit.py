"""CasADi JIT compilation: private build directories, compiled-function bookkeeping.

With a C compiler on the path a function is compiled (CasADi ``jit``, ``-O2``) in a private
temporary directory of the process (removed at exit; directories of killed processes are
swept by the next process that compiles); else it runs on CasADi's virtual machine.
``LOOPBEND_JIT=0`` forces the virtual machine. The compile step goes through
``solver.engine.cached_compile``, which keeps the object files in the shared build cache
(``solver.engine.build_cache``): a later process links them instead of compiling.
"""

from __future__ import annotations

import atexit
import logging
import os
import shlex
import shutil
import sys
import tempfile
from functools import lru_cache

import casadi as ca

from solver.engine import build_cache

_LOG = logging.getLogger(__name__)

JIT_ENV = "LOOPBEND_JIT"
"""Environment switch: ``0`` forces CasADi's virtual machine even when a compiler exists."""


def jit_available() -> bool:
    """True when a C compiler is on the path and the ``LOOPBEND_JIT`` switch is not ``0``."""
    if os.environ.get(JIT_ENV, "1") == "0":
        return False
    return _compiler_on(os.environ.get("PATH", ""))


@lru_cache(maxsize=8)
def _compiler_on(path: str) -> bool:
    """True when ``gcc`` or ``cc`` is on ``path`` (looked up once per PATH value)."""
    return shutil.which("gcc", path=path) is not None or shutil.which("cc", path=path) is not None


_JIT_DIRS: dict[int, str] = {}
_JIT_PREFIX = "loopbend-jit-"


def _sweep_stale_jit_directories() -> None:
    """Remove build directories left by processes of this package that no longer exist."""
    root = tempfile.gettempdir()
    for name in os.listdir(root):
        if not name.startswith(_JIT_PREFIX):
            continue
        pid_text = name[len(_JIT_PREFIX) :].split("-", 1)[0]
        if not pid_text.isdigit():
            continue
        try:
            os.kill(int(pid_text), 0)
        except ProcessLookupError:
            shutil.rmtree(os.path.join(root, name), ignore_errors=True)
        except OSError:
            pass  # exists (another user's process) or not ours to judge


def _jit_directory() -> str:
    """A private temporary directory of this process for compiled code (removed at exit).

    Named after the process id, so that directories of killed processes (no exit handler)
    are swept by the next process that compiles.
    """
    pid = os.getpid()
    if pid not in _JIT_DIRS:
        _sweep_stale_jit_directories()
        path = tempfile.mkdtemp(prefix=f"{_JIT_PREFIX}{pid}-")
        _JIT_DIRS[pid] = path

        def _remove(owner: int = pid, target: str = path) -> None:
            if os.getpid() == owner:  # forked children inherit the handler: not theirs
                shutil.rmtree(target, ignore_errors=True)

        atexit.register(_remove)
    return _JIT_DIRS[pid]


def _compile_command(compiler: str) -> str:
    """The compiler command CasADi's shell compiler runs: ``compiler`` through the object
    cache of ``solver.engine.cached_compile`` when there is a shared build cache."""
    cache = build_cache.cache_directory()
    if cache is None:
        return compiler
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "cached_compile.py")
    return " ".join(shlex.quote(a) for a in (sys.executable, "-I", script, cache, compiler))


def _jit_options() -> dict:
    """Function options for compiled evaluation with the system C compiler (``-O2``)."""
    compiler = _compile_command("gcc" if shutil.which("gcc") else "cc")
    directory = _jit_directory()
    return {
        "jit": True,
        "compiler": "shell",
        "jit_cleanup": False,  # the whole directory goes at exit
        "jit_name": "loopbend",
        "jit_options": {
            "compiler": compiler,
            "flags": ["-O2"],
            "verbose": False,
            "cleanup": False,
            "directory": directory + os.sep,
        },
    }


_COMPILED: set[str] = set()


def build_function(
    name: str, inputs: list, outputs: list, names: tuple, compiled: bool
) -> ca.Function:
    """A CasADi function, compiled with the system C compiler when asked (VM on failure)."""
    if compiled:
        try:
            f = ca.Function(name, inputs, outputs, *names, _jit_options())
        except RuntimeError as exc:
            _LOG.warning("compiling %s failed, using the virtual machine: %s", name, exc)
        else:
            _COMPILED.add(name)
            return f
    return ca.Function(name, inputs, outputs, *names)


def mark_compiled(function: ca.Function) -> None:
    """Record ``function`` (a wrapper whose work runs in compiled code) as compiled."""
    _COMPILED.add(function.name())


def is_compiled(function: ca.Function) -> bool:
    """True when ``function`` was built here as compiled code."""
    return function.name() in _COMPILED
