"""The shared build cache: one process compiles, the others load its library; the lock of a
process that died (SIGKILL) is taken over; a failed build leaves no partial file and no lock
held."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import casadi as ca
import numpy as np
import pytest

from solver.engine import background_build, build_cache, jit
from solver.engine.background_build import Background

pytestmark = pytest.mark.skipif(not jit.jit_available(), reason="no C compiler")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _function(name: str = "cache_probe") -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function(name, [x], [ca.sin(x) * ca.exp(x[0]) + ca.sumsqr(x)])


def _libraries(directory) -> list[str]:
    """Libraries and partial builds in ``directory`` (lock files stay: they hold no lock)."""
    return sorted(p.name for p in directory.iterdir() if not p.name.endswith(".lock"))


def _wait_ready(background: Background, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not background.ready:
        assert time.monotonic() < deadline, "the library never became ready"
        time.sleep(0.05)


def _in_another_process(cache: str, name: str) -> list[str]:
    probe = (
        "from tests.model.test_build_cache import _function\n"
        "from solver.engine.background_build import Background\n"
        f"b = Background(_function({name!r}))\n"
        "print(int(b._process is None), int(b.ready), b.get().class_name())\n"
    )
    return subprocess.run(
        [sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        env={**os.environ, build_cache.CACHE_ENV: cache},
        cwd=ROOT,
        check=True,
    ).stdout.split()


def test_a_second_process_loads_the_library_the_first_built(tmp_path, monkeypatch):
    monkeypatch.setenv(build_cache.CACHE_ENV, str(tmp_path))
    first = Background(_function())
    assert first.compiling, "nothing cached: this process compiles"
    _wait_ready(first)
    assert _libraries(tmp_path) == [os.path.basename(first.path)]
    assert not build_cache.holder_alive(first.path)  # the lock went with the build
    x = np.array([0.3, -1.2, 2.0])
    assert first.get().class_name() == "External"
    assert np.array_equal(first.get()(x).full(), _function()(x).full())
    # another process: the same source hashes to the same library, loaded with no compiler
    assert _in_another_process(str(tmp_path), "cache_probe") == ["1", "1", "External"]


def test_a_changed_function_gets_its_own_library(tmp_path, monkeypatch):
    monkeypatch.setenv(build_cache.CACHE_ENV, str(tmp_path))
    a = Background(_function("cache_probe_v"))
    x = ca.SX.sym("x", 3)
    b = Background(ca.Function("cache_probe_v", [x], [ca.cos(x)]))
    assert a.path != b.path and b.compiling
    _wait_ready(a)
    _wait_ready(b)
    assert np.allclose(b.get()(np.ones(3)).full().ravel(), np.cos(1.0))


def _holder(lock_path: str) -> subprocess.Popen:
    """Another process that takes the kernel lock on ``lock_path`` and keeps it."""
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys, time\n"
            "from filelock import FileLock\n"
            f"lock = FileLock({lock_path!r})\n"
            "lock.acquire()\n"
            "print('held', flush=True)\n"
            "time.sleep(600)\n",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout.readline().strip() == "held"
    return holder


def test_a_lock_of_a_dead_process_is_taken_over(tmp_path, monkeypatch):
    monkeypatch.setenv(build_cache.CACHE_ENV, str(tmp_path))
    first = Background(_function("cache_probe_locked"))
    _wait_ready(first)
    path = first.path
    os.unlink(path)
    holder = _holder(path + ".lock")  # a live holder: a second one waits, compiles nothing
    try:
        assert build_cache.holder_alive(path)
        waiting = Background(_function("cache_probe_locked"))
        assert not waiting.compiling and not waiting.ready
    finally:
        holder.kill()  # the holder dies mid-build: the kernel drops its lock
        holder.wait()
    _wait_ready(waiting)
    assert waiting.get().class_name() == "External"
    assert not build_cache.holder_alive(path)


def test_a_failed_build_leaves_no_lock_and_no_partial_file(tmp_path, monkeypatch):
    monkeypatch.setenv(build_cache.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(
        background_build, "BACKGROUND_FLAGS", ["-O1", "-shared", "-fPIC", "-fno-such"]
    )
    broken = Background(_function("cache_probe_broken"))
    assert broken.compiling
    broken._process.wait(timeout=60)
    assert broken.ready and broken.get().class_name() != "External"  # stays on the VM
    assert _libraries(tmp_path) == []  # no library, no partial file
    deadline = time.monotonic() + 10
    while build_cache.holder_alive(broken.path):  # the releasing thread runs on its own
        assert time.monotonic() < deadline, "the failed build's lock is still held"
        time.sleep(0.02)


def test_a_keyed_library_is_found_without_generating_its_code(tmp_path, monkeypatch):
    """With a key the library is named after it: a second Background of the same name and key
    loads it without running CasADi's code generator; another key builds another library."""
    monkeypatch.setenv(build_cache.CACHE_ENV, str(tmp_path))
    first = Background(_function("keyed_probe"), key="source-1")
    _wait_ready(first)
    assert first.loaded and os.path.exists(first.path)

    def no_codegen(*args, **kwargs):
        raise AssertionError("the C code was generated although the library is cached")

    monkeypatch.setattr(background_build.ca, "CodeGenerator", no_codegen)
    second = Background(_function("keyed_probe"), key="source-1")
    assert second.path == first.path and second.loaded and second._process is None
    x = np.array([0.3, -0.2, 0.7])
    assert np.array_equal(second.get()(x).full(), _function("keyed_probe")(x).full())
    monkeypatch.undo()
    monkeypatch.setenv(build_cache.CACHE_ENV, str(tmp_path))
    other = Background(_function("keyed_probe"), key="source-2")
    assert other.path != first.path
    _wait_ready(other)
    assert other.loaded
