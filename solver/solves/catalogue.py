"""The named physical parameters a user may fit or vary (MODEL.md 5.3, 5.4).

Each catalogue entry names one field of the ``Case`` (its unit is in the name) and how it
enters the rollout, exactly, as a CasADi expression (so every derivative through the
rollout is exact by AD):

- ``friction_coefficient``, ``protraction_force_N``: entries of the parameter vector;
- ``pdl_youngs_modulus_MPa``: the film law is linear in the modulus, so every entry it
  enters (``K^-1`` about the CR of the default root, and any other film-law compliance of
  the parameter vector) scales as ``E_ref / E``; which entries those are is probed once
  per case (doubling E must halve them exactly, else ValueError); with a caller's own 6x6
  stiffness the PDL film does not enter at all;
- ``cr_apical_mm``, ``cr_lingual_mm``: the default root is placed so that its stiffness
  about the CR does not change with them, so they enter only through ``r_CR0``; a caller's
  own stiffness (given about the bracket) is moved to the new CR, ``K^-1`` about the CR =
  ``T^-1 K_b^-1 T^-T``;
- ``bend_element_length_tip_mm``, ``bend_element_length_toe_mm``: only through bends given
  as moment pairs, ``beta = m h / (E I)`` (a bend given as an angle does not depend on h);
- ``loop_inclination_deg``, ``crown_inclination_deg``: entries of the parameter vector (in
  rad); their cosines and sines are taken inside the rollout. Signed: the fit works on
  ``log(value - origin)`` with ``origin`` -90 deg, below their schema limits.

``tests/model/test_catalogue.py`` checks the map against ``parameter_vector`` of the case
with the values put in, so a change of the rollout's inputs cannot slip past it.
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np

from solver.model import parameters as prm
from solver.model.case import Case
from solver.solves.catalogue_entries import (  # noqa: F401 - re-exported: the entries
    CATALOGUE,
    H_TIP,
    H_TOE,
    INDEX,
    NAMES,
    ORIGIN,
    PDL_E,
    N,
    Parameter,
    uses_pdl_film,
    values,
    with_values,
)


def _skew(r: ca.SX) -> ca.SX:
    return ca.vertcat(
        ca.horzcat(0, -r[2], r[1]), ca.horzcat(r[2], 0, -r[0]), ca.horzcat(-r[1], r[0], 0)
    )


@lru_cache(maxsize=1)
def params_map() -> ca.Function:
    """``(theta, theta_ref, params_ref, film, kinv_bracket, substructure) -> (params,
    d params / d theta)``.

    ``theta``: catalogue values; ``params_ref``: ``parameter_vector`` of the reference case
    whose catalogue values are ``theta_ref``; ``film``: 0/1 per entry, 1 where the entry is
    a film-law compliance (scales as 1/E); ``kinv_bracket``: with ``substructure`` = 1, the
    caller's ``K^-1`` about the bracket (row-major), moved to the CR of ``theta``.
    """
    th = ca.SX.sym("theta", N)
    th_ref = ca.SX.sym("theta_ref", N)
    p_ref = ca.SX.sym("params_ref", prm.PARAMS.size)
    film_mask = ca.SX.sym("film", prm.PARAMS.size)
    kinv_b = ca.SX.sym("kinv_bracket", 36)
    sub = ca.SX.sym("substructure")
    t = dict(zip(NAMES, ca.vertsplit(th), strict=True))
    scaled = p_ref * (1 + film_mask * (th_ref[PDL_E] / t["pdl_youngs_modulus_MPa"] - 1))
    v = prm.PARAMS.unpack_dict(scaled)
    v["friction_coefficient"] = t["friction_coefficient"]
    v["protraction_force_N"] = t["protraction_force_N"]
    v["loop_inclination_rad"] = t["loop_inclination_deg"] * (math.pi / 180.0)
    v["crown_inclination_rad"] = t["crown_inclination_deg"] * (math.pi / 180.0)
    r_cr = ca.vertcat(v["r_cr0_mm"][0], -t["cr_lingual_mm"], -t["cr_apical_mm"])
    v["r_cr0_mm"] = r_cr
    t_inv = ca.SX.eye(6)
    t_inv[0:3, 3:6] = -_skew(r_cr)  # motion about the CR -> about the bracket (origin)
    moved = t_inv @ ca.reshape(kinv_b, 6, 6).T @ t_inv.T
    kinv = (1 - sub) * ca.reshape(v["kinv"], 6, 6).T + sub * moved
    v["kinv"] = ca.reshape(kinv.T, 36, 1)
    p = prm.PARAMS.join(v)
    return ca.Function(
        "catalogue_params",
        [th, th_ref, p_ref, film_mask, kinv_b, sub],
        [p, ca.jacobian(p, th)],
        ["theta", "theta_ref", "params_ref", "film", "kinv_bracket", "substructure"],
        ["params", "jacobian"],
    )


def film_entries(case: Case, params_ref: np.ndarray) -> np.ndarray:
    """0/1 per parameter entry: 1 where doubling the PDL modulus halves the entry exactly.

    ValueError when an entry changes with the modulus in any other way (the map would not
    be exact).
    """
    e = case.molar.pdl.youngs_modulus_MPa
    doubled = prm.parameter_vector(with_values(case, {"pdl_youngs_modulus_MPa": 2.0 * e}))
    scale = np.zeros_like(params_ref)  # per entry of the layout: its largest |value|
    for entry in prm.PARAMS.entries:
        index = prm.PARAMS[entry.name]
        scale[index] = np.abs(params_ref[index]).max()
    scale = np.maximum(scale, 1e-300)
    changed = np.abs(doubled - params_ref) > 1e-12 * scale
    halved = np.abs(doubled - 0.5 * params_ref) <= 1e-9 * scale
    if np.any(changed & ~halved):
        bad = [prm.PARAMS.names[k] for k in np.flatnonzero(changed & ~halved)]
        raise ValueError(f"the PDL modulus enters {', '.join(bad[:4])} other than as 1/E")
    return changed.astype(float)


class Mapping:
    """The map of one reference case: catalogue values -> (params, d params / d theta)."""

    def __init__(self, case: Case) -> None:
        self.case = case
        self.theta_ref = values(case)
        self.params_ref = prm.parameter_vector(case)
        self.substructure = not uses_pdl_film(case)
        self.film = (
            np.zeros(self.params_ref.size)
            if self.substructure
            else film_entries(case, self.params_ref)
        )
        if self.substructure:
            kb = np.linalg.inv(np.asarray(case.molar.substructure_stiffness, dtype=float))
        else:
            kb = np.zeros((6, 6))
        self.kinv_bracket = kb.ravel()
        s = case.section()
        self.ei_Nmm2 = np.array([s.eiy_Nmm2, s.eiz_Nmm2])

    def params(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(params (PARAMS.size,), d params / d theta (PARAMS.size, N))."""
        p, j = params_map()(
            theta,
            self.theta_ref,
            self.params_ref,
            self.film,
            self.kinv_bracket,
            float(self.substructure),
        )
        return p.full().ravel(), j.full()

    def bends(
        self, theta: np.ndarray, angles_rad: np.ndarray, moments_Nmm: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(bends_rad (2,), d bends / d theta (2, N)): angles, or ``m h / (E I)`` per plane."""
        jac = np.zeros((2, N))
        if moments_Nmm is None:
            return np.asarray(angles_rad, dtype=float), jac
        m = np.asarray(moments_Nmm, dtype=float)
        h = np.array([theta[H_TIP], theta[H_TOE]])
        jac[0, H_TIP] = m[0] / self.ei_Nmm2[0]
        jac[1, H_TOE] = m[1] / self.ei_Nmm2[1]
        return m * h / self.ei_Nmm2, jac
