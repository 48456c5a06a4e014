"""The job table the solver workers run, and their warm-up."""

from __future__ import annotations

from collections.abc import Callable

from app import registry
from app.services.provenance import model_fingerprint

JOBS: dict[str, Callable[[dict], dict]] = {k.name: k.job_function() for k in registry.REGISTRY}
"""Job name -> job, one per ``app.registry`` entry (importing the service modules, which
import the solver only when a job runs)."""


DEFAULT_REQUESTS = (("simulate", {}), ("optimise", {}), ("optimise", {"objective": "trajectory"}))
"""What each worker runs once at start, after building its functions."""


def warm_up() -> None:
    """Build (and compile) the default solver functions once, at worker start."""
    from app.settings import get_settings
    from solver import api

    api.warm_up_simulate()
    api.warm_up_inverse(max_wall_s=get_settings().ipopt_max_wall_s)
    api.warm_up_bend_map()
    api.warm_up_robust(max_wall_s=get_settings().ipopt_max_wall_s)
    api.warm_up_tangent()  # marks the default step count for calibration and sensitivity
    # Ready means fast: run the default requests once, so that whatever they build on
    # first use (beyond the functions above) is built before the worker takes requests.
    for name, payload in DEFAULT_REQUESTS:
        JOBS[name](payload)
    model_fingerprint()
