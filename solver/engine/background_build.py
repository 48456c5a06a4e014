"""A CasADi function compiled in the background into the machine's shared build cache.

``Background(function)`` generates the function's C code at once; its library comes from
``solver.engine.build_cache``, where one process compiles it with the system C compiler at the
lowest priority (``solver.engine.compiler_process``, which dies with the process that asked).
Until the library is there, ``get()`` answers the function on CasADi's virtual machine
(the same numbers), afterwards the compiled library.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
import threading
from collections.abc import Callable, Sequence

import casadi as ca

from solver.engine import build_cache, jit

_LOG = logging.getLogger(__name__)


BACKGROUND_FLAGS = ["-O1", "-shared", "-fPIC"]
"""Compiler flags of the background builds. ``-O1`` builds the 4.6 MB of C of
``tangent_outputs_1500_3`` in 24 s and the 9 MB of ``tangent_final_1500_7`` in 59 s
(``-O2``: 182 s for the first alone); the first then runs in 10.7 ms, against 49 ms on the
virtual machine and 5.7 ms at ``-O2`` (quiet 2-core machine)."""


def _release_when_done(process: subprocess.Popen, lock) -> None:
    process.wait()
    build_cache.release(lock)


class Background:
    """A function on CasADi's virtual machine until its compiled library, from the shared
    cache (``solver.engine.build_cache``) or built there by the system C compiler in a background
    process, can be loaded. ``path``: the library's place in the cache ("" without one).
    ``extra_source``: C code appended to the function's own (e.g. a driver that calls it),
    part of the library and of its hash; a callable gets the generated C code and answers
    that text. ``also``: more functions generated into the same library. ``flags``: the
    compiler's flags (default ``BACKGROUND_FLAGS``). ``key``: what the generated C depends
    on besides the function's name (``solver.engine.source_key.source_key()`` for a function
    of the solver); the library is then named after the key, and loaded without generating
    the C when it is in the cache (generating the C of a large function takes seconds)."""

    def __init__(
        self,
        function: ca.Function,
        extra_source: str | Callable[[str], str] = "",
        also: Sequence[ca.Function] = (),
        flags: Sequence[str] = (),
        key: str | None = None,
    ) -> None:
        self.function = function
        self._flags = list(flags) or BACKGROUND_FLAGS
        self.path = ""
        self._process: subprocess.Popen | None = None
        self._pending = False
        self._loaded = False
        self._taken_over = False
        self._compiler = shutil.which("gcc") or shutil.which("cc")
        if self._compiler is None:
            return
        name = function.name()
        command = [os.path.basename(self._compiler), *self._flags, "-lm"]
        try:
            directory = jit._jit_directory()
            if key is not None:
                shared = build_cache.cache_directory() or directory
                self.path = build_cache.library_path(shared, name, b"key\0" + key.encode(), command)
                if os.path.exists(self.path) and self._load():
                    return
            generator = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            for f in (function, *also):
                generator.add(f)
            generator.generate(directory + os.sep)
            self._source = os.path.join(directory, f"{name}.c")
            with open(self._source) as f:
                generated = f.read()
            extra = extra_source(generated) if callable(extra_source) else extra_source
            if extra:
                with open(self._source, "a") as f:
                    f.write(extra)
            with open(self._source, "rb") as f:
                source = f.read()
            if key is None:
                shared = build_cache.cache_directory() or directory
                self.path = build_cache.library_path(shared, name, source, command)
        except (OSError, RuntimeError) as exc:
            _LOG.warning("background compilation of %s not started: %s", function.name(), exc)
            return
        self._pending = True
        self._start()

    def _start(self) -> None:
        """Load the cached library, or compile it if no live process is doing so."""
        if os.path.exists(self.path) and self._load():
            return
        lock = build_cache.try_lock(self.path)
        if lock is None:
            return  # another process compiles it: load it when it appears
        built = f"{self.path}.part-{os.getpid()}"
        try:
            process = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "solver.engine.compiler_process",  # lowest priority, dies with this process
                    str(os.getpid()),
                    "--install",
                    built,
                    self.path,
                    self._compiler,
                    *self._flags,
                    self._source,
                    "-o",
                    built,
                    "-lm",
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        except OSError as exc:
            build_cache.release(lock)
            self._pending = False
            _LOG.warning("background compilation of %s not started: %s", self.path, exc)
            return
        self._process = process
        # The lock is held while the compiler runs and dropped when it ends (the kernel drops
        # it if this process dies first; the compiler then dies with it).
        threading.Thread(target=_release_when_done, args=(process, lock), daemon=True).start()

    def _load(self) -> bool:
        self._pending = False
        try:
            self.function = ca.external(self.function.name(), self.path)
        except RuntimeError as exc:
            _LOG.warning("loading %s failed: %s", self.path, exc)
            return False
        self._loaded = True
        return True

    def get(self) -> ca.Function:
        """The compiled function once it is ready, else the virtual-machine one."""
        if not self._pending:
            return self.function
        process = self._process
        if process is not None:
            if process.poll() is None:
                return self.function
            self._process = None
            if process.returncode != 0:
                _LOG.warning("compiling %s failed (exit %s)", self.path, process.returncode)
                self._pending = False
                return self.function
        if os.path.exists(self.path):
            self._load()
        elif process is None and not self._taken_over and not build_cache.holder_alive(self.path):
            self._taken_over = True  # the process that compiled it died: compile it here
            self._start()
        return self.function

    @property
    def compiling(self) -> bool:
        """True while this process's own compiler runs."""
        return self._process is not None and self._process.poll() is None

    @property
    def loaded(self) -> bool:
        """True once the compiled library is in use (checks for it first)."""
        self.get()
        return self._loaded

    @property
    def ready(self) -> bool:
        """True when the compiled library is in use (or none is coming)."""
        self.get()
        return not self._pending
