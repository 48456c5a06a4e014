"""How the recommended bends depend on what is not known (MODEL.md 5.4).

At the optimum of the ``final`` objective the residuals ``r(m; theta)`` (final tip and
rotation, deg) vanish, so by the implicit-function rule

    dm/dtheta = -(dr/dm)^-1 dr/dtheta

exactly, with ``dr/dm`` and ``dr/dtheta`` from one tangent-linear rollout along seven
directions (friction, PDL modulus, CR offsets, force in the parameters; the two bends),
mapped through ``solver.solves.catalogue``. Bends as moments ``m = beta E I / h``: the element
lengths enter only through ``beta``, so ``d beta/d h = 0`` and ``dm/dh = -m/h`` (the angle a
clinician bends does not depend on how the moment pair is converted).

``uncertainty`` turns the derivatives into the linearised range of the recommended bends
over a box of parameter values, and verifies the recommended bends by forward runs at the
box's corners (up to 3 parameters; the first 64 Halton points of the box for more).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from solver.forward import tangent
from solver.model.case import Case
from solver.solves import catalogue as cat

_P_DIRECTIONS = [k for k in range(cat.N) if k not in (cat.H_TIP, cat.H_TOE)]
"""Catalogue entries that enter through the parameter vector (the element lengths enter
through the bends)."""
_ND = 7
"""Directions per tangent rollout (the warmed-up ``tangent.final_function`` width)."""
MAX_CORNER_PARAMETERS = 3
SAMPLED_POINTS = 64


@dataclass(frozen=True)
class Derivatives:
    """d(m1_Nmm, m2_Nmm, tip_back_deg, toe_in_deg)/d(parameter), per catalogue parameter."""

    values: dict[str, float]
    """The parameters' values in the case, catalogue units."""
    m1_Nmm: dict[str, float]
    m2_Nmm: dict[str, float]
    tip_back_deg: dict[str, float]
    toe_in_deg: dict[str, float]
    residual_jacobian_deg_per_Nmm: list[list[float]]
    """dr/dm: d(final tip, final rotation)/d(m1, m2), deg per N mm."""


def derivatives(
    case: Case, m_Nmm: tuple[float, float], compiled: bool | None = None
) -> Derivatives:
    """Implicit-function derivatives of the ``final`` optimum ``m_Nmm`` of ``case``."""
    mapping = cat.Mapping(case)
    theta = mapping.theta_ref
    params, dparams = mapping.params(theta)
    m = np.asarray(m_Nmm, dtype=float)
    h = theta[[cat.H_TIP, cat.H_TOE]]
    ei = mapping.ei_Nmm2
    bends = m * h / ei
    n_p = len(_P_DIRECTIONS)
    seeds_p = np.zeros((params.size, n_p + 2))
    seeds_b = np.zeros((2, n_p + 2))
    seeds_p[:, :n_p] = dparams[:, _P_DIRECTIONS]
    seeds_b[0, n_p] = seeds_b[1, n_p + 1] = 1.0
    from solver.forward import rollout as ro

    final = tangent.final_function(case.steps, _ND, compiled)
    theta_rows = ro.STATE["theta_rad"]
    chunks = []
    for start in range(0, n_p + 2, _ND):  # directions in groups of _ND, the last padded
        cols = slice(start, min(start + _ND, n_p + 2))
        sp, sb = np.zeros((params.size, _ND)), np.zeros((2, _ND))
        width = cols.stop - cols.start
        sp[:, :width], sb[:, :width] = seeds_p[:, cols], seeds_b[:, cols]
        dstate = final(params, bends, sp, sb)[1].full()[:, :width]
        # final tip = theta_y, rotation = -theta_z, in degrees
        chunks.append(
            np.degrees(np.vstack([dstate[theta_rows.start + 1], -dstate[theta_rows.start + 2]]))
        )
    dr = np.hstack(chunks)
    dr_db = dr[:, n_p : n_p + 2]
    dr_dm = dr_db * (h / ei)[None, :]
    dr_dtheta = np.zeros((2, cat.N))
    dr_dtheta[:, _P_DIRECTIONS] = dr[:, :n_p]
    dr_dtheta[:, cat.H_TIP] = dr_db[:, 0] * m[0] / ei[0]
    dr_dtheta[:, cat.H_TOE] = dr_db[:, 1] * m[1] / ei[1]
    dm = -np.linalg.solve(dr_dm, dr_dtheta)
    dbeta = (h / ei)[:, None] * dm
    dbeta[0, cat.H_TIP] += m[0] / ei[0]
    dbeta[1, cat.H_TOE] += m[1] / ei[1]
    dangle = np.degrees(dbeta)

    def named(row: np.ndarray) -> dict[str, float]:
        return {n: float(v) for n, v in zip(cat.NAMES, row, strict=True)}

    return Derivatives(
        values=named(theta),
        m1_Nmm=named(dm[0]),
        m2_Nmm=named(dm[1]),
        tip_back_deg=named(dangle[0]),
        toe_in_deg=named(dangle[1]),
        residual_jacobian_deg_per_Nmm=dr_dm.tolist(),
    )


@dataclass(frozen=True)
class Range:
    recommended: float
    low: float
    high: float


@dataclass(frozen=True)
class Point:
    parameters: dict[str, float]
    final_tip_deg: float | None
    final_rotation_deg: float | None
    closed_space: bool | None
    error: str | None
    """Why the forward run could not be made (None when it was)."""


@dataclass(frozen=True)
class Uncertainty:
    box: dict[str, tuple[float, float]]
    tip_back_deg: Range
    toe_in_deg: Range
    m1_Nmm: Range
    m2_Nmm: Range
    sampling: str
    """'corners' (every corner of the box) or 'halton' (the first 64 Halton points)."""
    points: list[Point]
    largest_abs_tip_deg: float | None
    largest_abs_rotation_deg: float | None


def _linear_range(
    centre: float,
    grads: dict[str, float],
    theta: dict[str, float],
    box: dict[str, tuple[float, float]],
) -> Range:
    low = high = centre
    for name, (lo, hi) in box.items():
        a, b = grads[name] * (lo - theta[name]), grads[name] * (hi - theta[name])
        low += min(a, b)
        high += max(a, b)
    return Range(centre, low, high)


_PRIMES = (2, 3, 5, 7, 11, 13, 17)


def _halton(n: int, dims: int) -> np.ndarray:
    """First ``n`` points (after the origin) of the Halton sequence in [0, 1)^dims."""
    out = np.empty((n, dims))
    for d in range(dims):
        base = _PRIMES[d]
        for i in range(n):
            k, f, x = i + 1, 1.0, 0.0
            while k > 0:
                f /= base
                x += f * (k % base)
                k //= base
            out[i, d] = x
    return out


def box_points(box: dict[str, tuple[float, float]]) -> tuple[str, list[dict[str, float]]]:
    """Every corner for up to 3 parameters, else the first 64 Halton points of the box."""
    names = list(box)
    if len(names) <= MAX_CORNER_PARAMETERS:
        corners = itertools.product(*[box[n] for n in names])
        return "corners", [dict(zip(names, c, strict=True)) for c in corners]
    lo = np.array([box[n][0] for n in names])
    hi = np.array([box[n][1] for n in names])
    pts = lo + _halton(SAMPLED_POINTS, len(names)) * (hi - lo)
    return "halton", [dict(zip(names, map(float, row), strict=True)) for row in pts]


def uncertainty(
    case: Case,
    derivs: Derivatives,
    tip_back_deg: float,
    toe_in_deg: float,
    m_Nmm: tuple[float, float],
    box: dict[str, tuple[float, float]],
) -> Uncertainty:
    """Linearised range of the bends over ``box`` and forward runs of the recommended angles
    at the box's points (bends held as angles: what the clinician bends)."""
    from solver.forward.simulate import simulate

    for name, (lo, hi) in box.items():
        if name not in cat.INDEX:
            raise ValueError(f"uncertainty: unknown parameter {name!r}")
        if not lo <= hi:
            raise ValueError(f"uncertainty.{name}: low {lo} above high {hi}")
    theta = derivs.values
    ranges = {
        key: _linear_range(centre, getattr(derivs, key), theta, box)
        for key, centre in (
            ("tip_back_deg", tip_back_deg),
            ("toe_in_deg", toe_in_deg),
            ("m1_Nmm", m_Nmm[0]),
            ("m2_Nmm", m_Nmm[1]),
        )
    }
    sampling, points = box_points(box)
    results = []
    for values in points:
        try:
            run = simulate(
                cat.with_values(case, values), tip_back_deg, toe_in_deg, history_every=case.steps
            )
        except ValueError as exc:
            results.append(Point(values, None, None, None, str(exc)))
            continue
        results.append(
            Point(values, run.final.tip_deg, run.final.rotation_deg, run.closed_space, None)
        )
    tips = [abs(p.final_tip_deg) for p in results if p.final_tip_deg is not None]
    rots = [abs(p.final_rotation_deg) for p in results if p.final_rotation_deg is not None]
    return Uncertainty(
        box=dict(box),
        sampling=sampling,
        points=results,
        largest_abs_tip_deg=max(tips) if tips else None,
        largest_abs_rotation_deg=max(rots) if rots else None,
        **ranges,
    )
