"""The JIT's compile step through the object cache (solver.engine.cached_compile): a second
compile of the same source with the same compiler and flags runs no compiler, in this
process or a new one, and the compiled function's numbers are the virtual machine's."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from solver.engine import cached_compile, jit

pytestmark = pytest.mark.skipif(not jit.jit_available(), reason="no C compiler")

ROOT = Path(__file__).resolve().parents[2]
SOURCE = "double twice(double x) { return 2.0 * x; }\n"


def _shim(directory: Path) -> Path:
    """A ``gcc`` that logs its arguments (one line a call) and runs the real compiler."""
    real = shutil.which("gcc") or shutil.which("cc")
    log = directory / "calls.log"
    shim = directory / "bin" / "gcc"
    shim.parent.mkdir()
    shim.write_text(f'#!/bin/sh\necho "$@" >> "{log}"\nexec "{real}" "$@"\n')
    shim.chmod(shim.stat().st_mode | stat.S_IXUSR)
    return log


def _compiles(log: Path) -> int:
    if not log.exists():
        return 0
    return sum(1 for line in log.read_text().splitlines() if " -c " in f" {line} ")


def test_second_compile_is_served_from_the_cache(tmp_path, monkeypatch):
    log = _shim(tmp_path)
    monkeypatch.setenv("PATH", f"{tmp_path / 'bin'}{os.pathsep}{os.environ['PATH']}")
    cache = tmp_path / "cache"
    cache.mkdir()
    source = tmp_path / "a.c"
    source.write_text(SOURCE)
    args = ["-O2", "-fPIC", "-c", str(source), "-o"]
    assert cached_compile.compile_cached(str(cache), "gcc", [*args, str(tmp_path / "1.o")]) == 0
    assert _compiles(log) == 1
    assert len(list(cache.glob("jit-*.o"))) == 1
    assert cached_compile.compile_cached(str(cache), "gcc", [*args, str(tmp_path / "2.o")]) == 0
    assert _compiles(log) == 1  # from the cache
    assert (tmp_path / "2.o").read_bytes() == (tmp_path / "1.o").read_bytes()
    # other flags, or another source, are another object
    other = ["-O1", "-fPIC", "-c", str(source), "-o", str(tmp_path / "3.o")]
    assert cached_compile.compile_cached(str(cache), "gcc", other) == 0
    assert _compiles(log) == 2
    source.write_text(SOURCE.replace("2.0", "3.0"))
    assert cached_compile.compile_cached(str(cache), "gcc", [*args, str(tmp_path / "4.o")]) == 0
    assert _compiles(log) == 3
    assert len(list(cache.glob("jit-*.o"))) == 3


def test_a_failed_compile_stores_nothing_and_fails(tmp_path):
    cache = tmp_path / "cache"
    cache.mkdir()
    source = tmp_path / "bad.c"
    source.write_text("this is not C\n")
    args = ["-O2", "-fPIC", "-c", str(source), "-o", str(tmp_path / "bad.o")]
    assert cached_compile.compile_cached(str(cache), "gcc", args) != 0
    assert list(cache.iterdir()) == []


def test_an_unwritable_cache_still_compiles(tmp_path):
    source = tmp_path / "a.c"
    source.write_text(SOURCE)
    missing = tmp_path / "no" / "such" / "cache"
    args = ["-O2", "-fPIC", "-c", str(source), "-o", str(tmp_path / "a.o")]
    assert cached_compile.compile_cached(str(missing), "gcc", args) == 0
    assert (tmp_path / "a.o").stat().st_size > 0


PROGRAM = """
import casadi as ca
from solver.engine import jit
x = ca.SX.sym("x", 3)
out = [ca.sin(x) * ca.exp(-x) + x ** 3]
compiled = jit.build_function("probe_cached", [x], out, (["x"], ["y"]), True)
plain = jit.build_function("probe_plain", [x], out, (["x"], ["y"]), False)
assert jit.is_compiled(compiled)
a, b = compiled([0.3, -1.7, 2.9]).full(), plain([0.3, -1.7, 2.9]).full()
print(repr(a.tobytes() == b.tobytes()))
"""


def test_a_new_process_links_the_stored_object(tmp_path):
    """Two processes compile the same CasADi function: the second runs no compile step,
    and both give the virtual machine's numbers bit for bit."""
    log = _shim(tmp_path)
    env = {
        **os.environ,
        "PATH": f"{tmp_path / 'bin'}{os.pathsep}{os.environ['PATH']}",
        "LOOPBEND_BUILD_CACHE": str(tmp_path / "cache"),
        "PYTHONPATH": str(ROOT),
    }
    env.pop("LOOPBEND_JIT", None)
    for expected_compiles in (1, 1):
        run = subprocess.run(
            [sys.executable, "-c", PROGRAM], env=env, capture_output=True, text=True, timeout=300
        )
        assert run.returncode == 0, run.stderr
        assert run.stdout.strip() == "True"
        assert _compiles(log) == expected_compiles
    assert len(list((tmp_path / "cache").glob("jit-*.o"))) == 1
