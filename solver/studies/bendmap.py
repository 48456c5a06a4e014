"""The bend map: the final state over a grid of tip-back and toe-in bends (one evaluation).

The grid is the Cartesian product of the tip-back and toe-in values (angles, deg), or of
the paper's moment pairs m1 and m2 (N mm, converted with the case's ``h`` and ``E I``:
``beta = m h / (E I)``, so a moment grid is an angle grid too). Every point is one forward
run of ``case.steps`` steps; all of them are one compiled evaluation over the grid on
two threads (``solver.forward.batch.final_records``), never a Python loop of rollouts. Arrays are
indexed
``[i][j]`` with ``i`` along tip-back (m1) and ``j`` along toe-in (m2). Signs as MODEL.md 1:
tip > 0 mesial crown, rotation > 0 mesial-in, mesial > 0 towards the premolar.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np

from solver.forward import batch
from solver.model import parameters as prm
from solver.model.bends import angles_from_moments, moments_from_angles
from solver.model.case import Case
from solver.studies.grid import axis_values

Axes = Literal["angles", "moments"]

UPRIGHT_DEG = 1.0
"""A point is 'upright' when both its final |tip| and |rotation| are at most this, deg."""


@dataclass(frozen=True)
class BendMap:
    """Final states on the grid; 2-D arrays ``[i, j]`` (tip-back i, toe-in j)."""

    axes: Axes
    tip_back_deg: np.ndarray
    toe_in_deg: np.ndarray
    m1_Nmm: np.ndarray
    m2_Nmm: np.ndarray
    tip_deg: np.ndarray
    rotation_deg: np.ndarray
    mesial_mm: np.ndarray
    net_force_N: np.ndarray
    steps_completed: np.ndarray
    closed_space: np.ndarray
    error: list[list[str | None]]
    steps_requested: int
    compiled: bool
    threads: int
    evaluation_ms: float

    @property
    def points(self) -> int:
        return int(self.tip_deg.size)

    @property
    def upright(self) -> np.ndarray:
        """True where both |tip| and |rotation| are within ``UPRIGHT_DEG`` (NaN: False)."""
        with np.errstate(invalid="ignore"):
            return (np.abs(self.tip_deg) <= UPRIGHT_DEG) & (
                np.abs(self.rotation_deg) <= UPRIGHT_DEG
            )

    def assumptions(self) -> list[str]:
        """What a reader of the map must know: steps, closed space, rejected points."""
        n = self.points
        closed = int(np.count_nonzero(self.closed_space))
        rejected = sum(e is not None for row in self.error for e in row)
        notes = [
            f"every point is a forward run of {self.steps_requested} remodelling steps "
            "from the unloaded start; the values are those after the last completed step"
        ]
        if closed:
            fewest = int(self.steps_completed.min())
            notes.append(
                f"{closed} of {n} points closed the space before step "
                f"{self.steps_requested} (fewest steps completed: {fewest}); their "
                "values are at the step before the bracket met the loop"
            )
        else:
            notes.append(
                f"all {n} points completed all {self.steps_requested} steps (no space closed)"
            )
        if rejected:
            notes.append(
                f"{rejected} of {n} points are rejected (the step rule diverges); "
                "their values are null"
            )
        if self.axes == "moments":
            notes.append(
                "moment pairs converted to bend angles with beta = m h / (E I) "
                "(case.mechanics: h of each plane)"
            )
        return notes


def bend_map(
    case: Case,
    first: tuple[float, float, float],
    second: tuple[float, float, float],
    axes: Axes = "angles",
    *,
    threads: int | None = None,
    chunk: int | None = None,
    progress: batch.Progress | None = None,
) -> BendMap:
    """The map over ``first`` (tip-back deg or m1 N mm) x ``second`` (toe-in deg or m2 N mm),
    each ``(start, stop, step)``: one vectorised evaluation (or one per ``chunk`` points,
    reporting ``progress(points_done, points)``). Raises ValueError for a case the model
    cannot run (a singular tooth stiffness)."""
    s, ht, hz = case.section(), case.mechanics.h_tip_mm(), case.mechanics.h_toe_mm()
    a1, a2 = axis_values(*first), axis_values(*second)
    if axes == "moments":
        m1, m2 = a1, a2
        tb = np.array([angles_from_moments(v, 0.0, s.eiy_Nmm2, s.eiz_Nmm2, ht, hz)[0] for v in m1])
        ti = np.array([angles_from_moments(0.0, v, s.eiy_Nmm2, s.eiz_Nmm2, ht, hz)[1] for v in m2])
    else:
        tb, ti = a1, a2
        m1 = np.array([moments_from_angles(v, 0.0, s.eiy_Nmm2, s.eiz_Nmm2, ht, hz)[0] for v in tb])
        m2 = np.array([moments_from_angles(0.0, v, s.eiy_Nmm2, s.eiz_Nmm2, ht, hz)[1] for v in ti])
    grid_tb, grid_ti = np.meshgrid(tb, ti, indexing="ij")
    bends = np.radians(np.vstack([grid_tb.ravel(), grid_ti.ravel()]))
    params = prm.parameter_vector(case)
    start = time.perf_counter()
    rec = batch.final_records(
        params, bends, case.steps, threads=threads, chunk=chunk, progress=progress
    )
    elapsed = 1e3 * (time.perf_counter() - start)
    shape = grid_tb.shape

    def grid(values: np.ndarray) -> np.ndarray:
        return np.asarray(values).reshape(shape)

    errors = [rec.error[i * shape[1] : (i + 1) * shape[1]] for i in range(shape[0])]
    return BendMap(
        axes=axes,
        tip_back_deg=tb,
        toe_in_deg=ti,
        m1_Nmm=m1,
        m2_Nmm=m2,
        tip_deg=grid(rec.tip_deg),
        rotation_deg=grid(rec.rotation_deg),
        mesial_mm=grid(rec.mesial_mm),
        net_force_N=grid(rec.net_force_N),
        steps_completed=grid(rec.steps_completed),
        closed_space=grid(rec.closed_space),
        error=errors,
        steps_requested=case.steps,
        compiled=rec.compiled,
        threads=rec.threads,
        evaluation_ms=elapsed,
    )


def warm_up(n_steps: int = 1500, points: int = 676) -> None:
    """Build the mapped evaluation of the default map once (e.g. at worker start; nothing is
    evaluated, the compiled rollout comes from ``solver.forward.simulate.warm_up``)."""
    batch.warm_up(n_steps, points)
