"""Flexibility of the real helix and of the bent rest shape at the bracket (MODEL.md 3.1, 5.2).

The planar model of ``solver.model.wire`` has a circular turn in the ``xz`` plane and straight legs
on one line. Two refinements, each exact within thin-wire (Euler-Bernoulli, Castigliano)
theory and both evaluated by Gauss-Legendre quadrature on the actual centerline:

- **Helix.** One full turn whose two legs are offset buccolingually by ``offset`` (mm): the
  mesial leg and the premolar clamp lie at ``y = -offset``, the turn advances ``+offset`` in
  ``y`` over its ``2 pi`` (centre line ``(a + r sin phi, -offset (1 - phi / 2 pi), r (cos phi
  - 1))``), the distal leg runs through the bracket on ``y = 0``. The section's wide side is
  carried along the turn: its ``e2`` axis is global ``y`` made normal to the tangent, so the
  helix angle (``offset / (pi D)``, 3.9 deg for one 0.025 in wire width on a 3 mm loop)
  turns the principal axes slightly and couples in-plane and out-of-plane bending.
- **Bent rest shape.** The tip-back / toe-in kink at the loop apex ``(a, -offset / 2, -D)``
  turns the second half of the turn and the distal leg rigidly by ``beta`` (``solver.model.bends``),
  positions, tangents and section axes alike, so that a moment about global ``z`` on the
  inclined leg is partly torsion. The turn is integrated as two halves (the kink splits it).
  The rotation is the Cayley transform of ``skew(beta)``: orthogonal, rational in ``beta``
  (smooth for AD at ``beta = 0``), equal to the exact rotation to second order.

Every function uses only CasADi-compatible scalar arithmetic on the lengths and the bends, so
the same code gives NumPy numbers and CasADi expressions (the rollout differentiates it).
The bracket point is the bent image of ``(xb, 0, 0)``; ``xb`` enters linearly, so ``Cw`` is
exactly a cubic in ``xb`` here too. With ``offset = 0`` and ``beta = 0`` the quadrature is the
planar model (``solver.model.wire.flexibility_entries``) to round-off, and the rollout adds only
the difference of two evaluations of this module, which is then exactly zero.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache
from math import pi
from typing import Any

import numpy as np

N_LEG = 2
"""Gauss points per straight leg (integrand quadratic in arc length: exact)."""
N_HALF_TURN = 8
"""Gauss points per half turn (trigonometric integrand: 1e-12 relative against the closed form)."""
_TINY = 1e-30


@lru_cache(maxsize=8)
def _gauss(n: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    x, w = np.polynomial.legendre.leggauss(n)
    return tuple(0.5 * (x + 1.0)), tuple(0.5 * w)


def _numeric_or_symbolic(name: str) -> Callable[[Any], Any]:
    """NumPy's function ``name`` as a float for a number, CasADi's for a symbol."""

    def f(x: Any) -> Any:
        if isinstance(x, float | int | np.floating):
            return float(getattr(np, name)(x))
        import casadi as ca

        return getattr(ca, name)(x)

    return f


_sqrt = _numeric_or_symbolic("sqrt")
_cos = _numeric_or_symbolic("cos")
_sin = _numeric_or_symbolic("sin")


def _cross(a: list, b: list) -> list:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _dot(a: list, b: list) -> Any:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cayley_minus_identity(beta: Any) -> list[list[Any]]:
    """``R - I`` for the Cayley rotation ``R = (I - S/2)^-1 (I + S/2)``, ``S = skew(beta)``.

    Written as ``(I - S/2)^-1 S`` in closed form (``2 / (1 + |beta|^2/4)`` times
    ``S + S^2 / 2``), so that it is exactly zero for ``beta = 0``.
    """
    bx, by, bz = beta[0], beta[1], beta[2]
    s = [[0.0, -bz, by], [bz, 0.0, -bx], [-by, bx, 0.0]]
    s2 = [[sum(s[i][k] * s[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    scale = 1.0 / (1.0 + 0.25 * (bx * bx + by * by + bz * bz))
    return [[scale * (s[i][j] + 0.5 * s2[i][j]) for j in range(3)] for i in range(3)]


def _turn(m: list[list[Any]], v: list) -> list:
    """``v + (R - I) v``."""
    return [v[i] + m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2] for i in range(3)]


def centerline_samples(
    xb_mm: Any,
    clamp_x_mm: Any,
    loop_x_mm: Any,
    loop_diameter_mm: Any,
    offset_mm: Any = 0.0,
    beta: Any = (0.0, 0.0, 0.0),
    inclination_rad: Any = 0.0,
) -> tuple[list[tuple[list, list, list, Any]], list]:
    """Quadrature samples ``(r, t, e2, ds)`` from the clamp to the bracket, and the bracket point.

    Lengths in mm; ``beta`` (rad) the rigid rotation of the part distal to the apex;
    ``inclination_rad`` (kappa) turns the turn's hanging part ``(0, 0, r (cos phi - 1))``
    about ``+x`` (``R_x(kappa)``: kappa < 0 puts the apex lingual) and its section's ``e2``
    from ``y`` to the loop's normal ``(0, cos kappa, sin kappa)``.
    """
    u, w = _gauss(N_LEG)
    v, wv = _gauss(N_HALF_TURN)
    c0, a, r, o = clamp_x_mm, loop_x_mm, 0.5 * loop_diameter_mm, offset_mm
    ey = [0.0, 1.0, 0.0]
    ex = [-1.0, 0.0, 0.0]  # running distally; the sign of t does not matter (it enters squared)
    rm = cayley_minus_identity(beta)
    ck, sk = _cos(inclination_rad), _sin(inclination_rad)
    apex = [a, -0.5 * o + 2.0 * r * sk, -2.0 * r * ck]

    def bend(point: list) -> list:
        return [
            apex[i] + p for i, p in enumerate(_turn(rm, [point[k] - apex[k] for k in range(3)]))
        ]

    out = []
    for uu, ww in zip(u, w, strict=True):  # mesial leg, clamp to loop
        out.append(([c0 + (a - c0) * uu, -o, 0.0], ex, ey, (c0 - a) * ww))
    pitch = o / (2.0 * pi)
    for half in (0, 1):
        for vv, ww in zip(v, wv, strict=True):
            phi = pi * (half + vv)
            s_, c_ = float(np.sin(phi)), float(np.cos(phi))
            hang = r * (c_ - 1.0)  # R_x(kappa) (0, 0, hang) = (0, -hang sk, hang ck)
            point = [a + r * s_, -o + pitch * phi - hang * sk, hang * ck]
            # |d point / d phi|^2 = r^2 + pitch^2 + 2 pitch r sin(phi) sin(kappa)
            norm_k = _sqrt(r * r + pitch * pitch + 2.0 * pitch * r * s_ * sk + _TINY)
            t = [r * c_ / norm_k, (pitch + r * s_ * sk) / norm_k, -r * s_ * ck / norm_k]
            nt = t[1] * ck + t[2] * sk  # loop normal n = (0, ck, sk), made normal to t
            scale = 1.0 / _sqrt(1.0 - nt * nt)
            e2 = [(0.0 - nt * t[0]) * scale, (ck - nt * t[1]) * scale, (sk - nt * t[2]) * scale]
            ds = pi * norm_k * ww
            if half == 1:
                point, t, e2 = bend(point), _turn(rm, t), _turn(rm, e2)
            out.append((point, t, e2, ds))
    tb = _turn(rm, ex)
    e2b = _turn(rm, ey)
    for uu, ww in zip(u, w, strict=True):  # distal leg, loop to bracket
        out.append((bend([a + (xb_mm - a) * uu, 0.0, 0.0]), tb, e2b, (a - xb_mm) * ww))
    return out, bend([xb_mm, 0.0, 0.0])


def flexibility_entries_general(
    xb_mm: Any,
    clamp_x_mm: Any,
    loop_x_mm: Any,
    loop_diameter_mm: Any,
    eiy_Nmm2: Any,
    eiz_Nmm2: Any,
    gj_Nmm2: Any,
    ea_N: Any,
    offset_mm: Any = 0.0,
    beta: Any = (0.0, 0.0, 0.0),
    entries: tuple[tuple[int, int], ...] | None = None,
    loop_only: bool = False,
    inclination_rad: Any = 0.0,
) -> dict[tuple[int, int], Any]:
    """``Cw(xb)`` entries ``(i, j)`` (loads Fx..Mz -> ux..rz; mm/N, 1/N, rad/(N mm)).

    ``entries`` None: the upper triangle and diagonal. ``loop_only``: integrate over the turn
    only (its contribution, e.g. to the relative rotation of the two legs).
    """
    if entries is None:
        entries = tuple((i, j) for i in range(6) for j in range(i, 6))
    samples, rb = centerline_samples(
        xb_mm, clamp_x_mm, loop_x_mm, loop_diameter_mm, offset_mm, beta, inclination_rad
    )
    if loop_only:
        samples = samples[N_LEG : N_LEG + 2 * N_HALF_TURN]
    comp = (1.0 / gj_Nmm2, 1.0 / eiy_Nmm2, 1.0 / eiz_Nmm2, 1.0 / ea_N)
    acc: dict[tuple[int, int], Any] = {e: 0.0 for e in entries}
    for point, t, e2, ds in samples:
        e3 = _cross(t, e2)
        d = [rb[k] - point[k] for k in range(3)]
        # Section loads per unit load j at the bracket: moment M_j(s) and force F_j.
        rows = []
        for axis in (t, e2, e3):  # moment components; forces: (d x e_j) . axis
            dxa = _cross(axis, d)  # (d x e_j) . axis = e_j . (axis x d)
            rows.append([dxa[0], dxa[1], dxa[2], axis[0], axis[1], axis[2]])
        rows.append([t[0], t[1], t[2], 0.0, 0.0, 0.0])
        for i, j in entries:
            acc[(i, j)] = acc[(i, j)] + ds * (
                comp[0] * rows[0][i] * rows[0][j]
                + comp[1] * rows[1][i] * rows[1][j]
                + comp[2] * rows[2][i] * rows[2][j]
                + comp[3] * rows[3][i] * rows[3][j]
            )
    return acc


def flexibility_matrix_general(
    xb_mm: float,
    clamp_x_mm: float,
    loop_x_mm: float,
    loop_diameter_mm: float,
    eiy_Nmm2: float,
    eiz_Nmm2: float,
    gj_Nmm2: float,
    ea_N: float,
    offset_mm: float = 0.0,
    beta: Any = (0.0, 0.0, 0.0),
    loop_only: bool = False,
    inclination_rad: float = 0.0,
) -> np.ndarray:
    """Numeric 6x6 ``Cw`` of :func:`flexibility_entries_general` (symmetric)."""
    acc = flexibility_entries_general(
        xb_mm,
        clamp_x_mm,
        loop_x_mm,
        loop_diameter_mm,
        eiy_Nmm2,
        eiz_Nmm2,
        gj_Nmm2,
        ea_N,
        offset_mm,
        tuple(beta),
        loop_only=loop_only,
        inclination_rad=inclination_rad,
    )
    out = np.zeros((6, 6))
    for (i, j), value in acc.items():
        out[i, j] = out[j, i] = float(value)
    return out
