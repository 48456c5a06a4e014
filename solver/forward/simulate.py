"""Public entry points of the forward model for the HTTP layer and the CLI.

Signs as MODEL.md 1: tip > 0 mesial crown tip, rotation > 0 mesial-in, mesial > 0 towards
the premolar, buccal > 0 buccal, extrusion > 0 occlusal. Bends positive when they oppose
tip (tip-back) and rotation (toe-in); degrees at this interface, radians inside.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass, fields

import numpy as np

from solver.engine import buffers
from solver.engine.jit import is_compiled
from solver.forward import batch, divergence, sensitivity
from solver.forward import rollout as ro
from solver.model import parameters as prm
from solver.model.bends import BendPair, case_angles_deg, case_bend_pair
from solver.model.case import DEFAULT_CASE, Case
from solver.model.plain import PlainDict
from solver.model.wire import (
    DOF_NAMES,
    HELD_DOFS,
    WireGeometry,
    flexibility_matrix,
    load_deflection_rate_N_per_mm,
    moment_to_force_ratio_mm,
    stiffness_transverse_rotational,
)


@dataclass(frozen=True, slots=True)
class StepRecord:
    """The molar after one remodelling step (step 0 = before any movement)."""

    step: int
    tip_deg: float
    rotation_deg: float
    mesial_mm: float
    extrusion_mm: float
    buccal_mm: float
    net_force_N: float
    friction_N: float
    anchorage_mesial_mm: float = 0.0
    """Anchorage unit's movement at the premolar bracket, mm; negative = distal = anchorage
    loss (always 0 with the fixed clamp)."""
    anchorage_extrusion_mm: float = 0.0
    """Anchorage unit's vertical movement at the premolar bracket, mm; + occlusal."""
    anchorage_tip_deg: float = 0.0
    """Anchorage unit's tip, deg; + mesial crown (towards the midline), - distal."""
    tip_tooth_deg: float = 0.0
    """Tip about the tooth's own buccolingual axis, deg (the occlusal-frame tip when the
    crown is not inclined or ``molar.crown_sets_tooth_frame`` is false)."""
    rotation_tooth_deg: float = 0.0
    """Rotation about the tooth's own long axis, deg, + mesial-in."""

    @property
    def molar_to_anchorage_ratio(self) -> float | None:
        """Molar's mesial movement over the anchorage's distal movement (both at their
        brackets); None while the anchorage has not moved distally (the fixed clamp)."""
        return movement_ratio(self.mesial_mm, self.anchorage_mesial_mm)

    def as_dict(self) -> dict[str, float]:
        """Plain dict (JSON-able; the row format of ``solver.figures.plot``)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class SimulationResult:
    """A forward run: final state, sampled history, space closure and timing."""

    tip_back_deg: float
    toe_in_deg: float
    m1_Nmm: float
    """Tip-back moment pair m1 = beta_tb E Iy / h, N mm."""
    m2_Nmm: float
    """Toe-in moment pair m2 = beta_ti E Iz / h, N mm."""
    steps_requested: int
    steps_completed: int
    final: StepRecord
    history: list[StepRecord]
    closed_space: bool
    closed_at_step: int | None
    """First step that would have put the bracket against the loop (not taken)."""
    travel_available_mm: float
    """Mesial travel the case allows before the bracket meets the loop, a - D/2 - W/2, mm."""
    compiled: bool
    """True when the rollout ran as compiled C code, False on CasADi's virtual machine."""
    rollout_ms: float
    timing_ms: float

    @property
    def warnings(self) -> list[str]:
        """What to know before acting on this run: an early space closure."""
        note = closure_note(self)
        return [note] if note else []

    @property
    def bends(self) -> BendPair:
        """The bends used, in both forms."""
        return BendPair(self.tip_back_deg, self.toe_in_deg, self.m1_Nmm, self.m2_Nmm)

    def history_dicts(self) -> list[dict[str, float]]:
        """The history as plain dicts."""
        return [r.as_dict() for r in self.history]

    def as_dict(self) -> dict[str, object]:
        """Plain nested dict (JSON-able)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["final"] = self.final.as_dict()
        out["history"] = self.history_dicts()
        return out


@dataclass(frozen=True)
class LoopForceSystem(PlainDict):
    """The wire's force system at one bracket position (MODEL.md 3.1)."""

    bracket_position_mm: float
    dof_names: list[str]
    flexibility_matrix: list[list[float]]
    """6x6 ``Cw``: (Fx,Fy,Fz,Mx,My,Mz) -> (ux,uy,uz,rx,ry,rz); mm/N, 1/N, rad/(N mm)."""
    stiffness_dofs: list[str]
    """Names of the held degrees of freedom, the rows and columns of ``stiffness_matrix``."""
    stiffness_matrix: list[list[float]]
    """Inverse of the held (uy,uz,rx,ry,rz) block, the wire free to slide."""
    load_deflection_rate_N_per_mm: float
    moment_to_force_ratio_mm: float


def resolve_bends(
    case: Case,
    tip_back_deg: float = 0.0,
    toe_in_deg: float = 0.0,
    m1_Nmm: float | None = None,
    m2_Nmm: float | None = None,
) -> tuple[float, float]:
    """Bend angles (deg) from angles or the paper's moment pairs ``m = beta E I / h``."""
    tb_m, ti_m = case_angles_deg(case, m1_Nmm or 0.0, m2_Nmm or 0.0)
    if m1_Nmm is not None:
        if tip_back_deg != 0.0:
            raise ValueError("give the tip-back as an angle or as a moment, not both")
        tip_back_deg = tb_m
    if m2_Nmm is not None:
        if toe_in_deg != 0.0:
            raise ValueError("give the toe-in as an angle or as a moment, not both")
        toe_in_deg = ti_m
    return float(tip_back_deg), float(toe_in_deg)


# Output columns in the field order of StepRecord (after ``step``).
_RECORD_COLUMNS = [ro.OUTPUTS[f.name] for f in fields(StepRecord) if f.name in ro.OUTPUTS]
_KINEMATICS = [
    ro.OUTPUTS[n]
    for n in (
        "tip_deg",
        "rotation_deg",
        "mesial_mm",
        "buccal_mm",
        "extrusion_mm",
        "anchorage_mesial_mm",
        "anchorage_extrusion_mm",
        "anchorage_tip_deg",
        "tip_tooth_deg",
        "rotation_tooth_deg",
    )
]
_MIN_ANCHORAGE_MOVEMENT_MM = 1e-9


def movement_ratio(mesial_mm: float, anchorage_mesial_mm: float) -> float | None:
    """Molar movement over anchorage loss (both mm at their brackets); None without loss."""
    if anchorage_mesial_mm < -_MIN_ANCHORAGE_MOVEMENT_MM:
        return mesial_mm / -anchorage_mesial_mm
    return None


def _record(step: int, row: list[float]) -> StepRecord:
    return StepRecord(step, *row)


_ANGLES = [ro.OUTPUTS["tip_deg"], ro.OUTPUTS["rotation_deg"]]


def _records(steps: list[int], outputs: np.ndarray) -> list[StepRecord]:
    """StepRecords of the 1-based ``steps`` (output row ``k - 1`` after step ``k``)."""
    rows = outputs[np.asarray(steps, dtype=int) - 1][:, _RECORD_COLUMNS].tolist()
    return [_record(k, row) for k, row in zip(steps, rows, strict=True)]


def _sample(outputs: np.ndarray, every: int) -> tuple[list[StepRecord], StepRecord, int | None]:
    """History every ``every`` steps plus the last valid one, the final record, closure step."""
    flags = np.flatnonzero(outputs[:, ro.OUTPUTS["closed"]] > 0.5)
    closed_at = int(flags[0]) + 1 if flags.size else None
    done = outputs.shape[0] if closed_at is None else closed_at - 1
    if done == 0:  # closed before the first step: report the start with the first forces
        start = outputs[:1].copy()
        start[0, _KINEMATICS] = 0.0
        record = _record(0, start[0, _RECORD_COLUMNS].tolist())
        return [record], record, closed_at
    steps = list(range(every, done + 1, every))
    if not steps or steps[-1] != done:
        steps.append(done)
    history = _records(steps, outputs)
    return history, history[-1], closed_at


def simulate(
    case: Case = DEFAULT_CASE,
    tip_back_deg: float = 0.0,
    toe_in_deg: float = 0.0,
    history_every: int = 1,
    *,
    m1_Nmm: float | None = None,
    m2_Nmm: float | None = None,
) -> SimulationResult:
    """Forward run of ``case.steps`` remodelling steps with the given bends.

    Bends in degrees, or as the moment pairs ``m1_Nmm`` (tip-back) and ``m2_Nmm`` (toe-in),
    N mm, converted with ``h = case.mechanics.h_tip_mm()`` and ``h_toe_mm()``.
    ``history_every`` >= 1 samples the history (the last completed step is always included).
    If the bracket would reach the loop the run stops there: ``closed_space`` is set and the
    history ends at the last step taken.
    Raises ValueError for a singular tooth stiffness or a diverging step rule.
    """
    if history_every < 1:
        raise ValueError(f"history_every must be >= 1, got {history_every}")
    start = time.perf_counter()
    tb_deg, ti_deg = resolve_bends(case, tip_back_deg, toe_in_deg, m1_Nmm, m2_Nmm)
    params = prm.parameter_vector(case)
    bends = prm.bend_vector(tb_deg, ti_deg)
    function = ro.rollout_function(case.steps)
    t0 = time.perf_counter()
    final_state, outputs = buffers.call(function, params, bends)  # no DM: see buffers
    rollout_ms = 1e3 * (time.perf_counter() - t0)
    outputs = outputs.T
    final_state = final_state.ravel()
    finite = bool(np.all(np.isfinite(outputs)) and np.all(np.isfinite(final_state)))
    angles = outputs[:, _ANGLES]
    done = len(outputs) - int(np.count_nonzero(outputs[:, ro.OUTPUTS["closed"]]))
    reason = divergence.verdict(
        finite,
        float(np.abs(angles).max()) if finite else math.inf,
        divergence.reversals(angles) if finite else 0,
        done,
        ro.overshoot_factor(params, bends, final_state) if finite else math.inf,
    )
    if reason is not None:
        raise ValueError(reason)
    history, final, closed_at = _sample(outputs, history_every)
    return SimulationResult(
        **asdict(case_bend_pair(case, tb_deg, ti_deg)),
        steps_requested=case.steps,
        steps_completed=final.step,
        final=final,
        history=history,
        closed_space=closed_at is not None,
        closed_at_step=closed_at,
        travel_available_mm=case.travel_available_mm(),
        compiled=is_compiled(function),
        rollout_ms=rollout_ms,
        timing_ms=1e3 * (time.perf_counter() - start),
    )


def final_run(
    case: Case,
    tip_back_deg: float,
    toe_in_deg: float,
    *,
    params: np.ndarray | None = None,
    constants: np.ndarray | None = None,
) -> SimulationResult:
    """``simulate(case, tip_back_deg, toe_in_deg, history_every=case.steps)``, the final
    record alone (the history is that record): through the compiled record steps of
    ``solver.forward.batch`` once they are loaded (about a third of the compiled rollout's
    cost; the same verdicts, the same outputs: tested), else :func:`simulate` itself.

    ``params``: ``parameter_vector(case)`` when the caller has it; ``constants``: the run's
    constants (``solver.forward.rollout.derived_function`` at these bends, one column), by
    default the compiled ones (``sensitivity.compiled_run_constants``) once they are built.
    Raises ValueError as :func:`simulate` does."""
    if not batch.library_ready():
        return simulate(case, tip_back_deg, toe_in_deg, history_every=case.steps)
    start = time.perf_counter()
    params = prm.parameter_vector(case) if params is None else params
    bends = prm.bend_vector(tip_back_deg, toe_in_deg).reshape(-1, 1)
    if constants is None:
        constants = sensitivity.compiled_run_constants(params, bends[:, 0])
    t0 = time.perf_counter()
    rec = batch.final_records(params, bends, case.steps, threads=1, run_constants=constants)
    rollout_ms = 1e3 * (time.perf_counter() - t0)
    return from_record(case, tip_back_deg, toe_in_deg, rec, 0, rollout_ms, start)


def from_record(
    case: Case,
    tip_back_deg: float,
    toe_in_deg: float,
    rec: batch.Records,
    k: int,
    rollout_ms: float = math.nan,
    start: float | None = None,
) -> SimulationResult:
    """:func:`final_run`'s answer from run ``k`` of ``rec`` (``solver.forward.batch``), a run
    of ``case`` at these bends (deg); ``start``: ``time.perf_counter()`` when the work began.
    Raises ValueError for a run the batch rejected."""
    if rec.error[k] is not None:
        raise ValueError(rec.error[k])
    done = int(rec.steps_completed[k])
    row = rec.outputs[:, k].copy()
    if done == 0:  # closed before the first step: the start with the first step's forces
        row[_KINEMATICS] = 0.0
    final = _record(done, row[_RECORD_COLUMNS].tolist())
    closed_at = done + 1 if done < case.steps else None
    start = time.perf_counter() if start is None else start
    return SimulationResult(
        **asdict(case_bend_pair(case, tip_back_deg, toe_in_deg)),
        steps_requested=case.steps,
        steps_completed=done,
        final=final,
        history=[final],
        closed_space=closed_at is not None,
        closed_at_step=closed_at,
        travel_available_mm=case.travel_available_mm(),
        compiled=rec.compiled,
        rollout_ms=rollout_ms,
        timing_ms=1e3 * (time.perf_counter() - start),
    )


def closure_note(result: SimulationResult) -> str | None:
    """One sentence on a run whose space closed before its last step (None otherwise)."""
    if not result.closed_space:
        return None
    return (
        f"the space closed: the bracket met the loop at step {result.closed_at_step} of "
        f"{result.steps_requested}, after {result.final.mesial_mm:.2f} mm of mesial travel "
        f"({result.travel_available_mm:.2f} mm available); the final state is the molar after "
        f"step {result.steps_completed}, the remaining "
        f"{result.steps_requested - result.steps_completed} steps were not run"
    )


def loop_force_system(
    case: Case = DEFAULT_CASE, bracket_position_mm: float = 0.0
) -> LoopForceSystem:
    """Flexibility, held-dof stiffness, load-deflection rate and M/F at a bracket position.

    ``bracket_position_mm`` is the bracket centre's x (mm, 0 = start, + mesial); it must
    leave the bracket clear of the loop (``x + W/2 < a - D/2``).
    """
    a, d = case.loop.distance_from_molar_bracket_mm, case.loop.diameter_mm
    limit = a - 0.5 * d - 0.5 * case.brackets.molar_bracket_width_mm
    if not math.isfinite(bracket_position_mm):
        raise ValueError(f"bracket_position_mm must be finite, got {bracket_position_mm}")
    if not bracket_position_mm < limit:
        raise ValueError(
            f"bracket_position_mm ({bracket_position_mm}) must be below {limit:.6g} mm: "
            "the bracket would touch the loop"
        )
    geom = WireGeometry.from_section(
        case.section(),
        case.brackets.interbracket_distance_mm,
        case.loop.distance_from_molar_bracket_mm,
        case.loop.diameter_mm,
    )
    cw = flexibility_matrix(float(bracket_position_mm), geom)
    return LoopForceSystem(
        bracket_position_mm=float(bracket_position_mm),
        dof_names=list(DOF_NAMES),
        flexibility_matrix=cw.tolist(),
        stiffness_dofs=[DOF_NAMES[i] for i in HELD_DOFS],
        stiffness_matrix=stiffness_transverse_rotational(cw).tolist(),
        load_deflection_rate_N_per_mm=load_deflection_rate_N_per_mm(cw),
        moment_to_force_ratio_mm=moment_to_force_ratio_mm(cw),
    )


def warm_up(step_counts: Iterable[int] = (DEFAULT_CASE.steps,)) -> None:
    """Build (and compile) the rollout for these step counts, e.g. at worker start."""
    for n in step_counts:
        ro.mark_hot(int(n))
        ro.rollout_function(int(n))
