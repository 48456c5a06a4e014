"""The compiled steps library gives CasADi's own numbers, bit for bit, on any number of
threads, with or without its lane copy of the step; the batch uses it once it is built and
CasADi's map before."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from solver.engine import jit, lanes, points
from solver.forward import batch
from solver.model import parameters as prm
from solver.model.case import Case
from tests.model import probes

pytestmark = pytest.mark.skipif(not jit.jit_available(), reason="no C compiler")


def _ready(lib: points.Steps) -> points.Steps:
    return probes.ready(lib, "steps", 120.0)


def _casadi(step: ca.Function, final: ca.Function, q: np.ndarray, n_steps: int) -> np.ndarray:
    """The same runs on CasADi's virtual machine: ``solver.engine.steps.roll``, then ``final``."""
    return probes.runs(step, final, n_steps).map(q.shape[1])(q).full()


@pytest.mark.parametrize(
    ("kind", "flags"),
    [(ca.SX, ()), (ca.SX, ("-DLOOPBEND_LANE_TARGETS=",)), (ca.MX, ())],
    ids=["SX", "SX-baseline-lanes", "MX"],
)
def test_steps_over_points_equal_casadi_on_any_thread_count(tmp_path, monkeypatch, kind, flags):
    """Also with the lanes built for the baseline processor alone (what a machine without
    AVX2 runs)."""
    monkeypatch.setenv("LOOPBEND_BUILD_CACHE", str(tmp_path))
    step, final = probes.probe(f"probe_{kind.__name__}", kind)
    lib = _ready(points.Steps(step, final, extra_flags=flags))
    # an SX step gets its lane copy; an MX one (calls, work arrays) runs point by point
    assert lib.lanes == (lanes.LANES if kind is ca.SX else 1)
    q = np.random.default_rng(3).uniform(0.05, 0.4, size=(2, 11))  # 2 lane groups + 3
    for n_steps in (0, 1, 37):
        expected = _casadi(step, final, q, n_steps)
        for threads in (1, 2, 3, 20):
            assert np.array_equal(lib.run(q, n_steps, threads), expected), (n_steps, threads)
    assert lib.run(np.empty((2, 0)), 5, 2).shape == (2, 0)
    with pytest.raises(ValueError, match="constants must be"):
        lib.run(np.zeros((3, 4)), 5, 2)


def test_functions_of_the_wrong_form_are_refused():
    z, q = ca.SX.sym("z", 3), ca.SX.sym("q", 2)
    final = ca.Function("f", [z, q], [z[0]])
    with pytest.raises(ValueError, match="one output"):
        points.Steps(ca.Function("s", [z, q], [z, q]), final)
    with pytest.raises(ValueError, match="carry to itself"):
        points.Steps(ca.Function("s", [z, q], [z[:2]]), final)
    with pytest.raises(ValueError, match="same constants"):
        points.Steps(ca.Function("s", [z, q[0]], [z]), final)


def test_the_lane_rewrite_refuses_code_it_does_not_know():
    step, _ = probes.probe("rewrite_probe")
    generator = ca.CodeGenerator("rewrite_probe.c", {"with_header": False})
    generator.add(step)
    source = generator.dump()
    code = lanes.lane_function(source, step.name(), 4, "lane_probe")
    assert "for (l=0; l<4; ++l)" in code and "in1[" in code and "out0[" in code
    with pytest.raises(lanes.Unsupported, match="no generated body"):
        lanes.lane_function(source, "no_such_function", 4, "lane_probe")
    broken = source.replace("if (res[0]!=0) res[0][0]=", "res[0][0]=", 1)
    with pytest.raises(lanes.Unsupported):
        lanes.lane_function(broken, step.name(), 4, "lane_probe")


def test_the_batch_record_steps_through_the_library_equal_casadis_map(monkeypatch):
    case = Case()
    p = prm.parameter_vector(case)
    rng = np.random.default_rng(5)
    bends = np.radians(rng.uniform(0.0, 25.0, (2, 9)))
    q = batch.constants(p, bends, 2)
    lib = _ready(points.library(batch._record_step(), batch._record_final()))
    assert lib.lanes == lanes.LANES
    expected = batch._mapped(case.steps, 9, 2)(q).full()
    assert np.array_equal(lib.run(q, case.steps, 2), expected)
    assert np.array_equal(lib.run(q, case.steps, 1), expected)
    # and the records the batch answers through it are those of CasADi's map
    fast = batch.final_records(p, bends, case.steps)
    monkeypatch.setattr(points.Steps, "ready", property(lambda self: False))  # CasADi's map
    slow = batch.final_records(p, bends, case.steps)
    for name in batch.FIELDS:
        assert np.array_equal(getattr(fast, name), getattr(slow, name)), name
    assert fast.error == slow.error


@pytest.mark.parametrize("lanes_", [1, 4])
def test_the_thread_spans_cover_every_point_once_on_lane_groups(lanes_):
    for n in range(0, 41):
        for threads in (1, 2, 3, 8):
            spans = points.parts(n, lanes_, threads)
            assert 1 <= len(spans) <= threads
            covered = [k for lo, hi in spans for k in range(lo, hi)]
            assert covered == list(range(n)), (n, threads, spans)
            groups = (n // lanes_) * lanes_ if lanes_ > 1 else 0
            for lo, _ in spans:  # a span starts on a lane group or among the points left
                assert lo % lanes_ == 0 or lo >= groups, (n, threads, spans)


def test_a_lane_copy_that_does_not_build_leaves_the_point_by_point_driver(tmp_path, monkeypatch):
    """If the compiler refuses the lane copy, the library is built again without it and
    still gives CasADi's numbers."""
    monkeypatch.setenv("LOOPBEND_BUILD_CACHE", str(tmp_path))
    monkeypatch.setattr(lanes, "lane_function", lambda *a: "#error this lane copy does not build\n")
    step, final = probes.probe("probe_broken_lanes")
    lib = _ready(points.Steps(step, final))
    assert lib.lanes == 1
    q = np.random.default_rng(4).uniform(0.05, 0.4, size=(2, 9))
    assert np.array_equal(lib.run(q, 25, 2), _casadi(step, final, q, 25))
