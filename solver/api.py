"""The solver's public API: every name ``app/`` may use, and nothing else of ``solver`` for it.

Names are looked up lazily (PEP 562): ``from solver.api import Case`` imports
``solver.model.case`` and nothing more, so the HTTP process can import request models (the
case, overrides, bend bounds, grid helpers, the sweep spec) without loading CasADi; a worker
imports the CasADi modules on its first use of a solve.

======================================  ==================================================
name                                    what
======================================  ==================================================
Case, DEFAULT_CASE, BendBounds          the protraction case, the paper's, the bend bounds
CaseOverride, apply_override            a partial case (robust scenarios) and its merge
moments_from_angles                     bend angles (deg) -> moment pairs m1, m2 (N mm)
beam_estimate                           the paper's closed form (equations 2 to 5)
axis_count                              points on a grid axis start..stop every step
SweepSpec                               a parameter sweep (the sweep file's JSON)
simulate, loop_force_system             forward run; the wire's force system at a bracket
note_request                            tell the compiled-code cache a step count was asked
optimise, InverseOptions                inverse solve (IPOPT) on the bends, its options
optimise_robust, RobustOptions          one pair of bends for several scenarios
fit, CalibrationOptions                 weighted least-squares fit of model parameters
Measurement, CalibrationObservation     an observed value; a run's bends and observations
FitParameter, FitPrior                  a parameter to fit; a Gaussian prior on it
CATALOGUE, CATALOGUE_INDEX              the fittable parameters; name -> index
catalogue_values, uses_pdl_film         a case's catalogue values; whether E_PDL matters
bend_derivatives, bend_uncertainty      d(bends)/d(parameter) at an optimum; over a box
MAX_CORNER_PARAMETERS                   most parameters whose box corners are all run
bend_map                                final states on a grid of bends (vectorised)
run_sweep, run_sweep_on_dask            a sweep here, or on a Dask cluster
validate_against_paper                  the paper's FE cases with its bend angles
moment_driven_table                     the FE cases driven by their moment pairs
FE_BODILY_LIMIT_DEG, FE_LEG_ANGLES_DEG  the paper's printed FE figures
FE_OPTIMUM_NMM                          the paper's optimal moment pairs m1, m2 (N mm)
holdout, holdout_table                  fit on two FE cases, predict the third; its table
coupling_holdout, COUPLING_FIT          the same with the loop inclination fitted too
load_fitted_case                        the case fitted on all three FE cases (provenance)
MolarAnatomy, Pdl, film_constants       a patient's tooth in a case; the PDL film's constants
build_anatomy_record, MeshError         a tooth mesh to its anatomy record (6x6, CR, axes)
universal_to_fdi                        tooth numbers
jit_available, build_cache_directory    the compiled engine: a compiler? where libraries go
library_being_built                     True while a process holds a library's build lock
PLOT_CONTENT_TYPES, case_title          image format -> content type; a case's title
render_simulation_plot                  tip, rotation and movement against step
Marker, paper_markers, render_map_plot  the bend map figure and its markers
warm_up_simulate, warm_up_inverse, ...  build (and compile) the default functions once
source_root, source_files               the solver's source directory and files (fingerprint)
======================================  ==================================================
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

_NAMES: dict[str, tuple[str, str]] = {
    # the physical model (NumPy and pydantic only)
    "Case": ("solver.model.case", "Case"),
    "DEFAULT_CASE": ("solver.model.case", "DEFAULT_CASE"),
    "BendBounds": ("solver.model.case", "BendBounds"),
    "CaseOverride": ("solver.model.overrides", "CaseOverride"),
    "apply_override": ("solver.model.overrides", "apply"),
    "moments_from_angles": ("solver.model.bends", "moments_from_angles"),
    "beam_estimate": ("solver.model.beam", "estimate"),
    # request models of studies (CasADi-free)
    "axis_count": ("solver.studies.grid", "axis_count"),
    "SweepSpec": ("solver.studies.sweep_spec", "SweepSpec"),
    # the forward run
    "simulate": ("solver.forward.simulate", "simulate"),
    "loop_force_system": ("solver.forward.simulate", "loop_force_system"),
    "note_request": ("solver.forward.rollout", "note_request"),
    "warm_up_simulate": ("solver.forward.simulate", "warm_up"),
    "warm_up_tangent": ("solver.forward.tangent", "warm_up"),
    # solves
    "optimise": ("solver.solves.inverse", "optimise"),
    "InverseOptions": ("solver.solves.inverse", "Options"),
    "warm_up_inverse": ("solver.solves.inverse", "warm_up"),
    "optimise_robust": ("solver.solves.robust", "optimise"),
    "RobustOptions": ("solver.solves.robust", "Options"),
    "warm_up_robust": ("solver.solves.robust", "warm_up"),
    "fit": ("solver.solves.calibrate", "fit"),
    "CalibrationOptions": ("solver.solves.calibrate", "Options"),
    "Measurement": ("solver.solves.calibrate", "Measurement"),
    "CalibrationObservation": ("solver.solves.calibrate", "Observation"),
    "FitParameter": ("solver.solves.calibrate", "FitParameter"),
    "FitPrior": ("solver.solves.calibrate", "Prior"),
    "ClosedObservation": ("solver.solves.calibrate", "ClosedObservation"),
    "CATALOGUE": ("solver.solves.catalogue_entries", "CATALOGUE"),
    "CATALOGUE_ORIGIN": ("solver.solves.catalogue_entries", "ORIGIN"),
    "CATALOGUE_INDEX": ("solver.solves.catalogue_entries", "INDEX"),
    "catalogue_values": ("solver.solves.catalogue_entries", "values"),
    "uses_pdl_film": ("solver.solves.catalogue_entries", "uses_pdl_film"),
    "bend_derivatives": ("solver.solves.bend_sensitivity", "derivatives"),
    "bend_uncertainty": ("solver.solves.bend_sensitivity", "uncertainty"),
    "MAX_CORNER_PARAMETERS": ("solver.solves.bend_sensitivity", "MAX_CORNER_PARAMETERS"),
    # studies
    "bend_map": ("solver.studies.bendmap", "bend_map"),
    "warm_up_bend_map": ("solver.studies.bendmap", "warm_up"),
    "run_sweep": ("solver.studies.sweep", "run"),
    "run_sweep_on_dask": ("solver.studies.sweep_dask", "run"),
    # the compiled engine's build cache (the image's build fills it)
    "jit_available": ("solver.engine.jit", "jit_available"),
    "build_cache_directory": ("solver.engine.build_cache", "cache_directory"),
    "library_being_built": ("solver.engine.build_cache", "holder_alive"),
    "source_files": ("solver.engine.source_key", "source_files"),
    # the patient's own tooth (a segmented mesh)
    "MolarAnatomy": ("solver.model.case", "MolarAnatomy"),
    "Pdl": ("solver.model.case", "Pdl"),
    "film_constants": ("solver.model.inputs", "film_constants"),
    "build_anatomy_record": ("solver.model.anatomy", "build_record"),
    "MeshError": ("solver.model.tooth_mesh", "MeshError"),
    "universal_to_fdi": ("solver.model.tooth_axes", "universal_to_fdi"),
    # validation against the paper
    "validate_against_paper": ("solver.validation.paper", "validate_against_paper"),
    "moment_driven_table": ("solver.validation.paper", "moment_driven_table"),
    "FE_BODILY_LIMIT_DEG": ("solver.validation.paper", "FE_BODILY_LIMIT_DEG"),
    "FE_LEG_ANGLES_DEG": ("solver.validation.paper", "FE_LEG_ANGLES_DEG"),
    "FE_OPTIMUM_NMM": ("solver.validation.paper", "FE_OPTIMUM_NMM"),
    "holdout": ("solver.validation.holdout", "holdout"),
    "holdout_table": ("solver.validation.holdout", "table"),
    "coupling_holdout": ("solver.validation.holdout", "coupling_holdout"),
    "COUPLING_FIT": ("solver.validation.holdout", "COUPLING_FIT"),
    "load_fitted_case": ("solver.validation.fitted_case", "load"),
    # figures
    "PLOT_CONTENT_TYPES": ("solver.figures.plot", "CONTENT_TYPES"),
    "case_title": ("solver.figures.plot", "case_title"),
    "render_simulation_plot": ("solver.figures.plot", "render_simulation_plot"),
    "Marker": ("solver.figures.mapplot", "Marker"),
    "paper_markers": ("solver.figures.mapplot", "paper_markers"),
    "render_map_plot": ("solver.figures.mapplot", "render_map_plot"),
}
"""Public name -> (module, attribute): what ``__getattr__`` imports on first use."""

__all__ = [
    "build_cache_directory",
    "jit_available",
    "library_being_built",
    "build_anatomy_record",
    "film_constants",
    "MeshError",
    "MolarAnatomy",
    "Pdl",
    "universal_to_fdi",
    "apply_override",
    "axis_count",
    "beam_estimate",
    "bend_derivatives",
    "bend_map",
    "bend_uncertainty",
    "BendBounds",
    "CalibrationObservation",
    "CalibrationOptions",
    "ClosedObservation",
    "Case",
    "case_title",
    "CaseOverride",
    "CATALOGUE",
    "CATALOGUE_INDEX",
    "CATALOGUE_ORIGIN",
    "catalogue_values",
    "DEFAULT_CASE",
    "FE_BODILY_LIMIT_DEG",
    "FE_LEG_ANGLES_DEG",
    "FE_OPTIMUM_NMM",
    "fit",
    "FitParameter",
    "FitPrior",
    "holdout",
    "holdout_table",
    "coupling_holdout",
    "COUPLING_FIT",
    "load_fitted_case",
    "InverseOptions",
    "loop_force_system",
    "Marker",
    "MAX_CORNER_PARAMETERS",
    "Measurement",
    "moment_driven_table",
    "moments_from_angles",
    "note_request",
    "optimise",
    "optimise_robust",
    "paper_markers",
    "PLOT_CONTENT_TYPES",
    "render_map_plot",
    "render_simulation_plot",
    "RobustOptions",
    "run_sweep",
    "run_sweep_on_dask",
    "simulate",
    "source_files",
    "source_root",
    "SweepSpec",
    "uses_pdl_film",
    "validate_against_paper",
    "warm_up_bend_map",
    "warm_up_inverse",
    "warm_up_robust",
    "warm_up_simulate",
    "warm_up_tangent",
]


def source_root() -> Path:
    """The directory of the ``solver`` package's source (what the model fingerprint hashes)."""
    return Path(__file__).resolve().parent


def __getattr__(name: str) -> Any:
    """Import the module of public ``name`` and return its attribute (not cached here, so the
    name always is the module's current attribute)."""
    try:
        module, attribute = _NAMES[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    return getattr(importlib.import_module(module), attribute)


def __dir__() -> list[str]:
    return __all__


if TYPE_CHECKING:  # what type checkers and editors see; never run
    from solver.engine.build_cache import cache_directory as build_cache_directory
    from solver.engine.build_cache import holder_alive as library_being_built
    from solver.engine.jit import jit_available
    from solver.engine.source_key import source_files
    from solver.figures.mapplot import Marker, paper_markers, render_map_plot
    from solver.figures.plot import CONTENT_TYPES as PLOT_CONTENT_TYPES
    from solver.figures.plot import case_title, render_simulation_plot
    from solver.forward.rollout import note_request
    from solver.forward.simulate import loop_force_system, simulate
    from solver.forward.simulate import warm_up as warm_up_simulate
    from solver.forward.tangent import warm_up as warm_up_tangent
    from solver.model.anatomy import build_record as build_anatomy_record
    from solver.model.beam import estimate as beam_estimate
    from solver.model.bends import moments_from_angles
    from solver.model.case import DEFAULT_CASE, BendBounds, Case, MolarAnatomy, Pdl
    from solver.model.inputs import film_constants
    from solver.model.overrides import CaseOverride
    from solver.model.overrides import apply as apply_override
    from solver.model.tooth_axes import universal_to_fdi
    from solver.model.tooth_mesh import MeshError
    from solver.solves.bend_sensitivity import MAX_CORNER_PARAMETERS
    from solver.solves.bend_sensitivity import derivatives as bend_derivatives
    from solver.solves.bend_sensitivity import uncertainty as bend_uncertainty
    from solver.solves.calibrate import ClosedObservation, FitParameter, Measurement, fit
    from solver.solves.calibrate import Observation as CalibrationObservation
    from solver.solves.calibrate import Options as CalibrationOptions
    from solver.solves.calibrate import Prior as FitPrior
    from solver.solves.catalogue_entries import CATALOGUE, uses_pdl_film
    from solver.solves.catalogue_entries import INDEX as CATALOGUE_INDEX
    from solver.solves.catalogue_entries import ORIGIN as CATALOGUE_ORIGIN
    from solver.solves.catalogue_entries import values as catalogue_values
    from solver.solves.inverse import Options as InverseOptions
    from solver.solves.inverse import optimise
    from solver.solves.inverse import warm_up as warm_up_inverse
    from solver.solves.robust import Options as RobustOptions
    from solver.solves.robust import optimise as optimise_robust
    from solver.solves.robust import warm_up as warm_up_robust
    from solver.studies.bendmap import bend_map
    from solver.studies.bendmap import warm_up as warm_up_bend_map
    from solver.studies.grid import axis_count
    from solver.studies.sweep import run as run_sweep
    from solver.studies.sweep_dask import run as run_sweep_on_dask
    from solver.studies.sweep_spec import SweepSpec
    from solver.validation.fitted_case import load as load_fitted_case
    from solver.validation.holdout import COUPLING_FIT, coupling_holdout, holdout
    from solver.validation.holdout import table as holdout_table
    from solver.validation.paper import (
        FE_BODILY_LIMIT_DEG,
        FE_LEG_ANGLES_DEG,
        FE_OPTIMUM_NMM,
        moment_driven_table,
        validate_against_paper,
    )
