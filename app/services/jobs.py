"""The job table the solver workers run, and their warm-up."""

from __future__ import annotations

from collections.abc import Callable

from app.services.anatomy_mesh import anatomy_job
from app.services.beam import beam_job
from app.services.bendmap import map_job, map_plot_job
from app.services.calibrate import calibrate_job
from app.services.loop import loop_job
from app.services.optimise import optimise_job
from app.services.plot import plot_job
from app.services.provenance import model_fingerprint
from app.services.simulate import simulate_job
from app.services.sweep import sweep_job

JOBS: dict[str, Callable[[dict], dict]] = {
    "beam": beam_job,
    "simulate": simulate_job,
    "loop": loop_job,
    "optimise": optimise_job,
    "plot": plot_job,
    "map": map_job,
    "map_plot": map_plot_job,
    "sweep": sweep_job,
    "calibrate": calibrate_job,
    "anatomy": anatomy_job,
}


DEFAULT_REQUESTS = (("simulate", {}), ("optimise", {}), ("optimise", {"objective": "trajectory"}))
"""What each worker runs once at start, after building its functions."""


def warm_up() -> None:
    """Build (and compile) the default solver functions once, at worker start."""
    from app.settings import get_settings
    from solver.forward import simulate, tangent
    from solver.solves import inverse, robust
    from solver.studies import bendmap

    simulate.warm_up()
    inverse.warm_up(max_wall_s=get_settings().ipopt_max_wall_s)
    bendmap.warm_up()
    robust.warm_up(max_wall_s=get_settings().ipopt_max_wall_s)
    tangent.warm_up()  # marks the default step count for calibration and sensitivity
    # Ready means fast: run the default requests once, so that whatever they build on
    # first use (beyond the functions above) is built before the worker takes requests.
    for name, payload in DEFAULT_REQUESTS:
        JOBS[name](payload)
    model_fingerprint()
