"""Tangent-linear rollout against central differences of the plain rollout."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from solver.engine import build_cache, jit
from solver.forward import rollout as ro
from solver.forward import tangent
from solver.model import parameters as prm
from solver.model.case import Case

N = 300


COMPILE_WAIT_S = 1200.0
"""How long the compiled test waits for the background build (a loaded 2-core machine)."""


def _tangent_functions(nd: int, compiled: bool):
    """(outputs, final) tangent functions: the virtual machine's, or the compiled libraries
    the service uses for hot step counts (built in the background into the shared build
    cache, so a second run loads them), waited for and checked to be the compiled ones."""
    if not compiled:
        return tangent.outputs_function(N, nd, False), tangent.final_function(N, nd, False)
    builds = [tangent._background(kind, N, nd) for kind in ("outputs", "final")]
    deadline = time.monotonic() + COMPILE_WAIT_S
    while not all(build.ready for build in builds):
        assert time.monotonic() < deadline, "the compiled tangent was never built"
        time.sleep(0.5)
    for build in builds:  # ready also means "none is coming": require the library
        assert build.path and os.path.exists(build.path), "compiling the tangent failed"
    return tuple(build.get() for build in builds)


@pytest.mark.parametrize(
    "compiled",
    [
        False,
        pytest.param(
            True, marks=pytest.mark.skipif(not jit.jit_available(), reason="no C compiler")
        ),
    ],
)
def test_directional_derivatives_match_central_differences(compiled):
    p = prm.parameter_vector(Case())
    b = np.radians([10.0, 5.0])
    nd = 3
    rng = np.random.default_rng(4)
    dp = np.zeros((p.size, nd))
    db = np.zeros((2, nd))
    dp[prm.PARAMS["friction_coefficient"], 0] = 1.0
    db[:, 1] = rng.standard_normal(2)
    dp[prm.PARAMS["kinv"], 2] = p[prm.PARAMS["kinv"]] * 0.5
    dp[prm.PARAMS["r_cr0_mm"], 2] = [0.0, 0.3, -0.7]
    select = np.zeros((N, tangent.SELECT_COLUMNS))
    steps = [1, 57, N]
    for col, s in enumerate(steps):
        select[s - 1, col] = 1.0
    outputs_function, final_function = _tangent_functions(nd, compiled)
    values, derivs = outputs_function(p, b, dp, db, select)
    values, derivs = values.full(), derivs.full()
    _, d_final = final_function(p, b, dp, db)
    rows = [ro.OUTPUTS[q] for q in tangent.QUANTITIES]
    final0, out0 = ro.run(p, b, N)
    assert values[:, : len(steps)] == pytest.approx(out0[np.array(steps) - 1][:, rows].T, rel=1e-12)
    n_q = len(tangent.QUANTITIES)
    for d in range(nd):
        h = 1e-6
        f_up, o_up = ro.run(p + h * dp[:, d], b + h * db[:, d], N)
        f_dn, o_dn = ro.run(p - h * dp[:, d], b - h * db[:, d], N)
        fd = ((o_up - o_dn) / (2 * h))[np.array(steps) - 1][:, rows].T
        ad = derivs[n_q * d : n_q * (d + 1), : len(steps)]
        assert np.abs(ad - fd).max() <= 1e-6 * max(np.abs(fd).max(), 1.0)
        fd_state = (f_up - f_dn) / (2 * h)
        assert np.abs(d_final.full()[:, d] - fd_state).max() <= 1e-6 * max(
            np.abs(fd_state).max(), 1.0
        )


_ORPHAN_PROBE = """
import time
from solver.forward import tangent
tangent.mark_hot(1500)
started = tangent._background("final", 1500, 7)._process is not None
print(int(started), flush=True)
time.sleep(120)
"""


def _compilers_of(pid: int) -> list[int]:
    """Live (non-zombie) processes whose command line names ``pid``'s build directory."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                cmdline = f.read().decode(errors="replace")
            with open(f"/proc/{entry}/stat") as f:
                state = f.read().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if f"loopbend-jit-{pid}-" in cmdline and state != "Z":
            found.append(int(entry))
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl death signal is Linux")
def test_background_compiler_dies_with_the_process_that_started_it(tmp_path):
    """A worker killed mid-compilation (timeout, shutdown) leaves no compiler running:
    neither the compiler driver nor its own children (cc1)."""
    if not jit.jit_available():
        pytest.skip("no C compiler: nothing is compiled in the background")
    env = {**os.environ, "LOOPBEND_BUILD_CACHE": str(tmp_path)}  # nothing cached: it compiles
    probe = subprocess.Popen(
        [sys.executable, "-c", _ORPHAN_PROBE], stdout=subprocess.PIPE, text=True, env=env
    )
    try:
        assert probe.stdout.readline().strip() == "1", "no background compilation started"
        deadline = time.monotonic() + 10.0
        while not any("cc1" in _name(p) for p in _compilers_of(probe.pid)):
            assert time.monotonic() < deadline, "the compiler proper (cc1) never started"
            time.sleep(0.05)
    finally:
        probe.kill()
        probe.wait()
    deadline = time.monotonic() + 10.0
    while _compilers_of(probe.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _compilers_of(probe.pid), "a compiler outlived the process that started it"
    left = [p for p in tmp_path.iterdir() if not p.name.endswith(".lock")]
    assert not left, "the killed build left a partial library"
    locks = list(tmp_path.glob("*.lock"))  # the file stays; the kernel lock went with its holder
    assert locks and not any(build_cache.holder_alive(str(p)[: -len(".lock")]) for p in locks)


def _name(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/comm") as f:
            return f.read().strip()
    except OSError:
        return ""
