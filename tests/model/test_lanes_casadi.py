"""The lane rewrite reads the C that this CasADi generates for the project's own steps.

The rewrite parses CasADi's generated code as text; a CasADi it was not tested on may write
other code. Then these tests fail, loudly, instead of the service silently running point by
point: pin CasADi (``pyproject.toml``) or extend ``solver.engine.lanes`` and its tests, then
add the minor version to ``TESTED_CASADI``.
"""

from __future__ import annotations

import casadi as ca
import pytest

from solver.engine import lanes
from solver.forward import batch, sensitivity


def test_this_casadi_is_one_the_rewrite_was_tested_on():
    assert lanes.tested_casadi(ca.__version__), (
        f"CasADi {ca.__version__} is not in solver.engine.lanes.TESTED_CASADI "
        f"{lanes.TESTED_CASADI}: the generated-C parser was never tested on it"
    )


def test_tested_casadi_reads_minor_versions():
    assert lanes.tested_casadi("3.8.0") and lanes.tested_casadi("3.8.11")
    assert not lanes.tested_casadi("3.9.0") and not lanes.tested_casadi("3.7.2")


def _generated(function: ca.Function, tmp_path) -> str:
    generator = ca.CodeGenerator(f"{function.name()}.c", {"with_header": False})
    generator.add(function)
    generator.generate(str(tmp_path) + "/")
    return (tmp_path / f"{function.name()}.c").read_text()


@pytest.mark.parametrize(
    "function",
    [
        pytest.param(lambda: batch._record_step(), id="batch-record-step"),
        pytest.param(lambda: sensitivity._library_functions()[0], id="sensitivity-step"),
    ],
)
def test_every_step_the_service_runs_gets_its_lane_copy(function, tmp_path):
    """No ``Unsupported`` for the steps the map, sweeps and solves run in lanes."""
    step = function()
    code = lanes.lane_function(_generated(step, tmp_path), step.name(), lanes.LANES, "probe")
    assert "probe" in code
