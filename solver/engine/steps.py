"""Many steps of one step function as a chunked CasADi ``mapaccum``.

``roll(step, x0, c, n)``: ``step(x, c) -> (x_next[, y])`` applied ``n`` times from ``x0``
with the same constants ``c``. The steps run in an inner ``mapaccum`` over chunks of
``CHUNK_STEPS`` steps nested in one over the chunks, so that the constants are broadcast
once per chunk instead of copied for every step (the work memory then grows by the state
and outputs per step, not by the constants).
"""

from __future__ import annotations

import casadi as ca

CHUNK_STEPS = 100
"""Steps per inner ``mapaccum``."""


def _results(res: object) -> list:
    return list(res) if isinstance(res, (list, tuple)) else [res]


def roll(
    step: ca.Function, x0: ca.MX, c: ca.MX, n: int, with_outputs: bool = False
) -> tuple[ca.MX, ca.MX | None]:
    """(state after ``n`` steps, the steps' outputs ``(n_y, n)`` or None)."""
    if n < 1:
        raise ValueError(f"n_steps must be >= 1, got {n}")
    chunk = min(n, CHUNK_STEPS)
    n_chunks, rest = divmod(n, chunk)
    n_y = step.size1_out(1) if with_outputs else 0
    x, pieces = x0, []
    if n_chunks:
        xs = ca.MX.sym("xs", step.size1_in(0))
        cs = ca.MX.sym("cs", step.size1_in(1))
        res = _results(step.mapaccum(f"{step.name()}_chunk_steps", chunk)(xs, cs))
        outs = [res[0][:, -1]] + ([ca.vec(res[1])] if with_outputs else [])
        chunk_f = ca.Function(f"{step.name()}_chunk", [xs, cs], outs)
        res = _results(chunk_f.mapaccum(f"{step.name()}_chunks", n_chunks)(x, c))
        x = res[0][:, -1]
        if with_outputs:
            pieces.append(ca.reshape(res[1], n_y, chunk * n_chunks))
    if rest:
        res = _results(step.mapaccum(f"{step.name()}_tail", rest)(x, c))
        x = res[0][:, -1]
        if with_outputs:
            pieces.append(res[1])
    return x, (ca.horzcat(*pieces) if with_outputs else None)
