"""Bracket contact: slot play, wire couple and transverse force, edge forces, friction.

MODEL.md 3.3. Every function uses only CasADi's scalar operations, so it accepts Python
floats (returns floats) and CasADi SX/MX expressions alike (one definition for the
rollout graph and for numeric checks).

Per bending plane the bracket imposes the transverse mismatch ``d`` (mm) between the
bracket and the unloaded bent wire and the rotation mismatch ``psi`` (rad, tooth
rotation minus bend rotation); the wire's end rotation is free inside the slot play
``+-play`` and held beyond it. With the wire compliances ``c_dd, c_dr, c_rr`` (mm/N,
1/N, rad/(N mm)) and the axial couplings ``c_dx = C[d, 0]``, ``c_rx = C[r, 0]``:

    r_free = (c_dr / c_dd) d + (c_rx - c_dr c_dx / c_dd) Fx
    k_eff  = 1 / (c_rr - c_dr^2 / c_dd)
    M      = k_eff * deadzone(psi - r_free, play)
    F      = (d - c_dr M - c_dx Fx) / c_dd

``F`` (N) and ``M`` (N mm) are the loads the bracket applies TO the wire; the tooth
receives ``-F`` and ``-M``. Planes: xz uses ``(d_z, r_y) -> (Fz, My)``, xy uses
``(d_y, r_z) -> (Fy, Mz)``.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

DEADZONE_EPS_RAD = 1e-4
"""Smoothing width of the slot-play deadzone (rad)."""

ABS_EPS_N = 1e-6
"""Smoothing of ``|N|`` in the friction law (N): ``sqrt(N^2 + eps^2)`` overstates each
edge force by at most 1e-6 N, i.e. friction by at most ``4 mu 1e-6`` N."""


def softplus(x: Any) -> Any:
    """Numerically stable ``log(1 + exp(x))`` = ``max(x, 0) + log1p(exp(-|x|))``."""
    return ca.fmax(x, 0.0) + ca.log1p(ca.exp(-ca.fabs(x)))


def deadzone(x: Any, play: Any, eps: Any = DEADZONE_EPS_RAD) -> Any:
    """Smooth deadzone ``eps (softplus((x - p)/eps) - softplus((-x - p)/eps))``.

    Tends to ``x - p`` for ``x >> p``, ``x + p`` for ``x << -p`` and 0 inside ``|x| < p``
    (rad in, rad out); odd in ``x``, slope in ``(0, 1)``, infinitely differentiable.
    """
    return eps * (softplus((x - play) / eps) - softplus((-x - play) / eps))


def smooth_abs(x: Any, eps: Any = ABS_EPS_N) -> Any:
    """``sqrt(x^2 + eps^2)``, a differentiable ``|x|`` (same units as ``x``)."""
    return ca.sqrt(x * x + eps * eps)


def plane_loads(
    d: Any,
    psi: Any,
    play: Any,
    fx: Any,
    c_dd: Any,
    c_dr: Any,
    c_rr: Any,
    c_dx: Any,
    c_rx: Any,
) -> tuple[Any, Any]:
    """Transverse force ``F`` (N) and couple ``M`` (N mm) the bracket applies to the wire.

    ``d`` mm, ``psi`` and ``play`` rad, ``fx`` the known axial load on the wire (N).
    """
    ratio = c_dr / c_dd
    r_free = ratio * d + (c_rx - ratio * c_dx) * fx
    k_eff = 1.0 / (c_rr - ratio * c_dr)
    couple = k_eff * deadzone(psi - r_free, play)
    force = (d - c_dr * couple - c_dx * fx) / c_dd
    return force, couple


def edge_forces(force: Any, couple: Any, width: Any) -> tuple[Any, Any]:
    """The two slot-edge normal forces ``F/2 + M/W`` and ``F/2 - M/W`` (N) of one plane."""
    half = 0.5 * force
    lever = couple / width
    return half + lever, half - lever


def friction_force(
    f_y: Any, m_z: Any, f_z: Any, m_y: Any, width: Any, mu: Any, eps: Any = ABS_EPS_N
) -> Any:
    """Friction ``mu * sum |N|`` over the four edge forces of both planes (N, positive).

    In steady translation (``F = 0``) this is ``2 mu (|My| + |Mz|) / W``, the paper's
    ``2 mu (N1 + N2)``.
    """
    n1, n2 = edge_forces(f_z, m_y, width)
    n3, n4 = edge_forces(f_y, m_z, width)
    total = smooth_abs(n1, eps) + smooth_abs(n2, eps) + smooth_abs(n3, eps) + smooth_abs(n4, eps)
    return mu * total
