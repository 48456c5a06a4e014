"""Calling a CasADi function on NumPy arrays without a ``DM`` per argument and result.

``call(function, *args)`` evaluates ``function`` through its raw buffers
(``Function.buffer``): each argument's non-zeros are read from a float64 array, and each
result is written straight into a new NumPy array of the output's shape (column-major, as
CasADi stores it). The numbers are CasADi's own (the same evaluation); only the conversion
``DM.full()`` is skipped, which for a rollout's 1500-step outputs costs more than the
compiled rollout itself. Dense inputs and outputs only; a failed evaluation raises
RuntimeError, as a call on ``DM``s does.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def call(function: ca.Function, *args: object) -> list[np.ndarray]:
    """``function(*args)`` as NumPy arrays (``(size1, size2)`` each, Fortran order); every
    input and output must be dense and every input given."""
    if len(args) != function.n_in():
        raise ValueError(f"{function.name()} takes {function.n_in()} inputs, got {len(args)}")
    inputs = []
    for i, a in enumerate(args):
        x = np.ascontiguousarray(np.asarray(a, dtype=np.float64).ravel(order="F"))
        if x.size != function.nnz_in(i) or not function.sparsity_in(i).is_dense():
            raise ValueError(
                f"{function.name()} input {i}: {x.size} values for a dense "
                f"{function.size1_in(i)} x {function.size2_in(i)} input"
            )
        inputs.append(x)
    outputs = []
    for i in range(function.n_out()):
        if not function.sparsity_out(i).is_dense():
            raise ValueError(f"{function.name()} output {i} is sparse")
        outputs.append(np.empty((function.size1_out(i), function.size2_out(i)), order="F"))
    buffer, evaluate = function.buffer()
    for i, x in enumerate(inputs):
        buffer.set_arg(i, memoryview(x))
    for i, y in enumerate(outputs):
        buffer.set_res(i, memoryview(y.reshape(-1, order="F")))
    evaluate()
    if buffer.ret():
        raise RuntimeError(f"{function.name()} failed to evaluate (flag {buffer.ret()})")
    return outputs
