"""What a parameter sweep runs: the sweep file's JSON (``SweepSpec``), CasADi-free.

The request model of ``loopbend sweep`` and of ``POST /v1/sweep``: pydantic and NumPy only, so
the HTTP process can validate a sweep without loading the solver. Running it is
``solver.studies.sweep`` (which re-exports these names).
"""

from __future__ import annotations

import itertools
import math
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from solver.model.case import Case
from solver.studies.grid import axis_count, axis_values

BEND_PATHS = ("bends.tip_back_deg", "bends.toe_in_deg", "bends.m1_Nmm", "bends.m2_Nmm")


def case_field_paths(model: type[BaseModel] = Case, prefix: str = "") -> dict[str, type]:
    """Dotted path -> Python type of every scalar field of the case (lists left out)."""
    out: dict[str, type] = {}
    for name, info in model.model_fields.items():
        ann = info.annotation
        path = f"{prefix}{name}"
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            out.update(case_field_paths(ann, path + "."))
        elif ann in (int, float, bool):
            out[path] = ann
        elif getattr(ann, "__origin__", None) is Literal:
            out[path] = str
    return out


CASE_PATHS = case_field_paths()


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, strict=True)


class Range(_Strict):
    """A range of values: ``num`` evenly spaced (or every ``step``) from start to stop."""

    start: float = Field(description="First value (random sampling: lower end).")
    stop: float = Field(description="Last value, included (random sampling: upper end).")
    num: int | None = Field(None, ge=1, le=100_000, description="Number of values (cartesian).")
    step: float | None = Field(None, gt=0, description="Spacing of the values (cartesian).")

    @model_validator(mode="after")
    def _one_spacing(self) -> Range:
        if self.num is not None and self.step is not None:
            raise PydanticCustomError("num_or_step", "give num or step, not both")
        if not self.start <= self.stop:
            raise PydanticCustomError(
                "start_not_above_stop", f"start ({self.start}) must not exceed stop ({self.stop})"
            )
        return self

    def count(self) -> int:
        """Number of cartesian values (ValueError without num or step)."""
        if self.num is not None:
            return self.num
        if self.step is not None:
            return axis_count(self.start, self.stop, self.step)
        raise ValueError("a cartesian range needs num or step")

    def values(self) -> list[float]:
        """The cartesian values (ValueError without num or step)."""
        if self.num is not None:
            return np.linspace(self.start, self.stop, self.num).tolist()
        if self.step is not None:
            return axis_values(self.start, self.stop, self.step).tolist()
        raise ValueError("a cartesian range needs num or step")


Values = list[float | int | str | bool] | Range


class SweepSpec(_Strict):
    """What to sweep (the JSON of ``loopbend sweep``)."""

    case: Case = Field(default_factory=Case, description="Base case ({} = the paper's case).")
    bends: dict[str, float] = Field(
        default_factory=dict,
        description="Base bends: tip_back_deg / toe_in_deg, or m1_Nmm / m2_Nmm; default none.",
    )
    vary: dict[str, Values] = Field(
        default_factory=dict,
        description="Field path -> list of values or range; paths are case fields "
        "(e.g. mechanics.friction_coefficient) or bends.tip_back_deg, bends.toe_in_deg, "
        "bends.m1_Nmm, bends.m2_Nmm.",
    )
    sampling: Literal["cartesian", "random"] = Field(
        "cartesian", description="Every combination, or random."
    )
    samples: int | None = Field(None, ge=1, description="Rows to draw (random sampling).")
    seed: int = Field(0, ge=0, description="Seed of the random sampling.")

    @field_validator("bends")
    @classmethod
    def _bend_names(cls, value: dict[str, float]) -> dict[str, float]:
        unknown = set(value) - {p.split(".")[1] for p in BEND_PATHS}
        if unknown:
            raise PydanticCustomError(
                "known_bend",
                f"unknown bend {sorted(unknown)[0]!r}: use "
                "tip_back_deg, toe_in_deg, m1_Nmm or m2_Nmm",
            )
        return value

    @field_validator("vary")
    @classmethod
    def _known_paths(cls, value: dict[str, Values]) -> dict[str, Values]:
        for path, values in value.items():
            if path not in CASE_PATHS and path not in BEND_PATHS:
                raise PydanticCustomError(
                    "known_field",
                    f"{path!r} is not a case field or a bend (e.g. "
                    "mechanics.friction_coefficient, loop.diameter_mm, bends.tip_back_deg)",
                )
            if isinstance(values, list) and not values:
                raise PydanticCustomError("non_empty", f"{path}: give at least one value")
        return value

    @model_validator(mode="after")
    def _consistent(self) -> SweepSpec:
        names = set(self.bends) | {p.split(".")[1] for p in self.vary if p in BEND_PATHS}
        for angle, moment in (("tip_back_deg", "m1_Nmm"), ("toe_in_deg", "m2_Nmm")):
            if angle in names and moment in names:
                raise PydanticCustomError(
                    "angle_or_moment",
                    f"give {angle} or {moment}, not both (bends as angles or as moment pairs)",
                )
        if self.sampling == "random":
            if self.samples is None:
                raise PydanticCustomError(
                    "samples_required", "random sampling needs samples (the number of rows)"
                )
        else:
            for path, values in self.vary.items():
                if isinstance(values, Range) and values.num is None and values.step is None:
                    raise PydanticCustomError(
                        "num_or_step", f"vary.{path}: a cartesian range needs num or step"
                    )
        return self

    def row_count(self) -> int:
        """Rows the sweep gives (without generating them)."""
        if self.sampling == "random":
            return int(self.samples or 0)
        return math.prod(len(v) if isinstance(v, list) else v.count() for v in self.vary.values())

    def longest_run(self) -> int:
        """The most remodelling steps any row runs (``steps`` varied, or the base case's)."""
        values = self.vary.get("steps")
        if values is None:
            return self.case.steps
        if isinstance(values, Range):
            return math.floor(values.stop)
        numbers = [v for v in values if isinstance(v, int) and not isinstance(v, bool)]
        return max(numbers, default=self.case.steps)

    def rows(self) -> list[dict[str, Any]]:
        """The varied inputs of every row, ``{path: value}``, in row order."""
        paths = list(self.vary)
        if self.sampling == "cartesian":
            axes = [
                v if isinstance(v, list) else _typed(path, v.values())
                for path, v in self.vary.items()
            ]
            return [dict(zip(paths, combo, strict=True)) for combo in itertools.product(*axes)]
        rng = np.random.default_rng(self.seed)
        n = int(self.samples or 0)
        columns: dict[str, list] = {}
        for path, values in self.vary.items():
            if isinstance(values, list):
                columns[path] = [values[i] for i in rng.integers(0, len(values), n)]
            elif CASE_PATHS.get(path) is int:
                columns[path] = rng.integers(
                    math.ceil(values.start), math.floor(values.stop) + 1, n
                ).tolist()
            else:
                columns[path] = rng.uniform(values.start, values.stop, n).tolist()
        return [{p: columns[p][i] for p in paths} for i in range(n)]


def _typed(path: str, values: list[float]) -> list:
    """Range values of an integer field as ints (a whole float), others unchanged."""
    if CASE_PATHS.get(path) is int:
        return [int(v) if float(v).is_integer() else v for v in values]
    return values
