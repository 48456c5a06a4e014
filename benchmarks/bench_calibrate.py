"""Calibration and answer-sensitivity benchmark (in-process, warm, compiled as the service:
the fit and the sensitivity through the tangent lanes, ``solver.forward.tangent``).

    .venv/bin/python benchmarks/bench_calibrate.py [--runs 30]

1. A 3-parameter fit (friction, PDL modulus, CR apical offset) on 3 observations (final tip,
   rotation and distance of three bend pairs, made by the forward model with known values):
   median of ``solver.solves.calibrate.fit`` against, in the same run, SciPy's ``least_squares``
   (trust region, finite-difference Jacobian) on the same compiled rollout and residuals.
2. ``/v1/optimise``'s service function with and without ``"sensitivity": true``: medians
   and their difference, plus the sensitivity computation alone.

``--recovery`` instead prints the synthetic-recovery table of docs/VALIDATION.md: 20 fits
of noisy observations (the set-up of tests/model/test_calibrate.py, seed 2024).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np
from scipy.optimize import least_squares
from timing import markdown_table, times_ms

from app.schemas import OptimiseRequest
from app.services.optimise import optimise_job
from solver.forward import rollout as ro
from solver.forward.simulate import simulate
from solver.model.case import Case
from solver.solves import calibrate as cal
from solver.solves import catalogue as cat
from solver.solves import inverse

TRUE = {"friction_coefficient": 0.22, "pdl_youngs_modulus_MPa": 0.2, "cr_apical_mm": 8.0}
BENDS = [(0.0, 0.0), (10.0, 3.0), (14.0, 6.0)]


def _median_ms(f, runs: int) -> float:
    f()
    return statistics.median(times_ms(f, runs))


def recovery(repeats: int = 20, seed: int = 2024, noise_deg: float = 0.1) -> None:
    """Markdown table: fitted values against the truth, SE against the spread."""
    case = Case()
    truth = cat.with_values(case, TRUE)
    pairs = [(0.0, 0.0), (10.0, 3.0), (14.0, 6.0), (6.0, 8.0)]
    runs = [simulate(truth, tb, ti, history_every=500) for tb, ti in pairs]
    values = cat.values(case)
    fit = [
        cal.FitParameter(
            n, *cat.CATALOGUE[cat.INDEX[n]].default_bounds(), float(values[cat.INDEX[n]])
        )
        for n in TRUE
    ]
    rng = np.random.default_rng(seed)
    fitted, errors = [], []
    for _ in range(repeats):
        obs = [
            cal.Observation(
                tuple(
                    cal.Measurement(
                        q, getattr(rec, q) + noise_deg * rng.standard_normal(), noise_deg, rec.step
                    )
                    for rec in run.history
                    for q in ("tip_deg", "rotation_deg")
                ),
                angles_deg=bends,
            )
            for bends, run in zip(pairs, runs, strict=True)
        ]
        r = cal.fit(case, obs, fit)
        fitted.append([p.value for p in r.parameters])
        errors.append([p.standard_error for p in r.parameters])
    fitted, errors = np.array(fitted), np.array(errors)
    spread = fitted.std(axis=0, ddof=1)
    z = np.abs(fitted - np.array(list(TRUE.values()))) / errors
    header = (
        "parameter",
        "true",
        "start",
        "mean fitted",
        "largest abs(error) / SE",
        "median SE",
        f"spread over {repeats} fits",
        "median SE / spread",
    )
    rows = [
        (
            name,
            f"{TRUE[name]:g}",
            f"{values[cat.INDEX[name]]:g}",
            f"{fitted[:, k].mean():.4f}",
            f"{z[:, k].max():.2f}",
            f"{np.median(errors[:, k]):.4f}",
            f"{spread[k]:.4f}",
            f"{np.median(errors[:, k]) / spread[k]:.2f}",
        )
        for k, name in enumerate(TRUE)
    ]
    print(markdown_table(header, rows))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--recovery", action="store_true", help="print the recovery table")
    args = ap.parse_args()
    case = Case()
    if args.recovery:
        from solver.forward import tangent

        ro.mark_hot(case.steps)
        tangent.mark_hot(case.steps)
        recovery()
        return
    ro.mark_hot(case.steps)
    inverse.warm_up(case.steps)
    from solver.forward import tangent

    tangent.warm_up(case.steps)  # as a worker: the lane libraries (waited for), the rest later
    for lib in (tangent.quantities_library(), tangent.final_state_library()):
        if lib is not None:
            lib.wait(600.0)
    tangent.wait_directions_build(900.0)  # the constants' directions, compiled
    truth = cat.with_values(case, TRUE)
    obs = []
    for tb, ti in BENDS:
        f = simulate(truth, tb, ti, history_every=case.steps).final
        obs.append(
            cal.Observation(
                (
                    cal.Measurement("tip_deg", f.tip_deg, 0.1),
                    cal.Measurement("rotation_deg", f.rotation_deg, 0.1),
                    cal.Measurement("mesial_mm", f.mesial_mm, 0.05),
                ),
                angles_deg=(tb, ti),
            )
        )
    values = cat.values(case)
    fit = [
        cal.FitParameter(
            n, *cat.CATALOGUE[cat.INDEX[n]].default_bounds(), float(values[cat.INDEX[n]])
        )
        for n in TRUE
    ]
    result = cal.fit(case, obs, fit)
    t_fit = _median_ms(lambda: cal.fit(case, obs, fit), args.runs)

    mapping = cat.Mapping(case)
    rollout = ro.rollout_function(case.steps)
    rows = [ro.OUTPUTS[q] for q in ("tip_deg", "rotation_deg", "mesial_mm")]
    y_obs = np.array([m.value for o in obs for m in o.measurements])
    sig = np.array([m.sigma for o in obs for m in o.measurements])
    idx = [cat.INDEX[n] for n in TRUE]

    def residuals(z: np.ndarray) -> np.ndarray:
        th = mapping.theta_ref.copy()
        th[idx] = np.exp(z)
        p, _ = mapping.params(th)
        y = [rollout(p, np.radians([tb, ti]))[1].full()[rows, -1] for tb, ti in BENDS]
        return (np.concatenate(y) - y_obs) / sig

    z0 = np.log([f.start for f in fit])
    ref = least_squares(residuals, z0, method="trf", xtol=1e-10, ftol=1e-12)
    t_ref = _median_ms(
        lambda: least_squares(residuals, z0, method="trf", xtol=1e-10, ftol=1e-12),
        max(5, args.runs // 3),
    )

    plain = OptimiseRequest.model_validate({}).model_dump(mode="json")
    sens = OptimiseRequest.model_validate({"sensitivity": True}).model_dump(mode="json")
    optimise_job(plain), optimise_job(sens)
    pairs = []
    for _ in range(args.runs):  # interleaved, so that load changes hit both alike
        t = time.perf_counter()
        optimise_job(plain)
        t_mid = time.perf_counter()
        optimise_job(sens)
        pairs.append((t_mid - t, time.perf_counter() - t_mid))
    t_plain = 1e3 * statistics.median(a for a, _ in pairs)
    t_sens = 1e3 * statistics.median(b for _, b in pairs)
    t_diff = 1e3 * statistics.median(b - a for a, b in pairs)
    r = inverse.optimise(case)
    from solver.solves import bend_sensitivity as bs

    t_alone = _median_ms(lambda: bs.derivatives(case, (r.m1_Nmm, r.m2_Nmm)), args.runs)

    print(
        f"machine: {os.cpu_count()} cores, {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, load {os.getloadavg()[0]:.2f}"
    )
    print(
        f"fit (3 parameters, 3 observations, 9 values): median {t_fit:.1f} ms, "
        f"{result.iterations} IPOPT iterations, status {result.status}; fitted "
        + ", ".join(f"{p.name} {p.value:.6g}" for p in result.parameters)
    )
    print(
        f"SciPy least_squares, finite differences, same rollout: median {t_ref:.1f} ms "
        f"({ref.nfev} residual evaluations), {t_ref / t_fit:.1f}x the IPOPT fit"
    )
    print(
        f"optimise_job: plain {t_plain:.2f} ms, with sensitivity {t_sens:.2f} ms, "
        f"median paired difference {t_diff:+.2f} ms; sensitivity alone {t_alone:.2f} ms"
    )


if __name__ == "__main__":
    main()
