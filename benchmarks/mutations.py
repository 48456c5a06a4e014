"""Mutation check: plant each known bug in a copy of the tree and see which test fails.

    .venv/bin/python benchmarks/mutations.py [--only NAME ...] [--no-baseline] [--keep]

For each mutation below: copy the tracked files (and uncommitted edits) of this checkout to
a temporary directory, apply the one textual change (every ``old`` must occur exactly as
often as stated), run the named tests there with this checkout's virtual environment
(``PYTHONPATH`` set to the copy, so the copy's ``solver`` and ``app`` are the ones
imported; a private compiled-library cache for the mutations of compiled code, so the
shared cache never holds mutated code), and print the tests that failed (a test that
errors, e.g. a fixture whose workers did not start, is listed apart: not a catch). A
mutation that no named test catches is a gap. A baseline run of all named tests on an
unmutated copy comes first: they must pass.

Not collected by pytest (it lives in ``benchmarks/``) and not run in CI: the compiled-
tangent mutation compiles two functions (minutes on a small machine).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYTHON = ROOT / ".venv" / "bin" / "python"


@dataclass(frozen=True)
class Edit:
    """Replace ``old`` by ``new`` in ``path``; ``old`` occurs exactly ``count`` times."""

    path: str
    old: str
    new: str
    count: int = 1


@dataclass(frozen=True)
class Mutation:
    """A planted bug (one or more edits) and the tests expected to catch it."""

    name: str
    what: str
    edits: tuple[Edit, ...]
    tests: tuple[str, ...]
    private_cache: bool = False
    """True when the edit changes code that is compiled into the shared build cache (the
    rollout step, the tangent): its libraries then go to a cache of the copy's own. The
    others use the shared cache (their compiled code is unchanged), without which the
    service's workers compile at start-up and, on a loaded machine, time out."""


SIMULATE_BEAM = (
    "tests/model/test_simulate.py::test_steady_tip_and_rotation_match_beam_theory_with_play"
)

MUTATIONS = (
    Mutation(
        "friction-feedback-removed",
        "the friction's axial load on the loop dropped, in the rollout and its NumPy reference",
        (
            Edit("solver/forward/rollout.py", "c.play_tip_rad, f_prev,", "c.play_tip_rad, 0.0,"),
            Edit(
                "solver/forward/rollout.py",
                "c.play_rotation_rad, f_prev,",
                "c.play_rotation_rad, 0.0,",
            ),
            Edit("solver/forward/reference.py", "play_y, f_prev)", "play_y, 0.0)"),
            Edit("solver/forward/reference.py", "play_z, f_prev)", "play_z, 0.0)"),
        ),
        (SIMULATE_BEAM,),
        private_cache=True,
    ),
    Mutation(
        "plays-swapped",
        "the two slot plays swapped in the parameter vector (rollout and reference alike)",
        (
            Edit(
                "solver/model/parameters.py",
                "play_tip_rad=case.play_tip_rad(),\n"
                "        play_rotation_rad=case.play_rotation_rad(),",
                "play_tip_rad=case.play_rotation_rad(),\n"
                "        play_rotation_rad=case.play_tip_rad(),",
            ),
        ),
        (SIMULATE_BEAM, "tests/model/test_parameters_by_hand.py"),
    ),
    Mutation(
        "trajectory-weights-swapped",
        "the trajectory objective's tip and rotation weights swapped (value and derivatives)",
        (
            Edit(
                "solver/solves/inverse.py",
                "ca.vertcat(sw[0] * tip, sw[1] * rot)",
                "ca.vertcat(sw[1] * tip, sw[0] * rot)",
                count=2,
            ),
            Edit(
                "solver/solves/inverse.py",
                "ca.vertcat(sw[0] * j_tip, sw[1] * j_rot)",
                "ca.vertcat(sw[1] * j_tip, sw[0] * j_rot)",
            ),
        ),
        (
            "tests/model/test_inverse.py::test_trajectory_objective_keeps_the_tooth_more_upright",
            "tests/model/test_inverse.py::test_trajectory_weights_act_on_their_own_angle",
            "tests/model/test_inverse.py::"
            "test_weighted_trajectory_answer_is_the_minimum_of_the_weighted_history",
        ),
    ),
    Mutation(
        "stiffness-shift-sign-flipped",
        "the lever arm of stiffness_about (a 6x6 moved between points) with the wrong sign",
        (Edit("solver/model/pdl.py", "t[:3, 3:] = -skew(", "t[:3, 3:] = skew("),),
        (
            "tests/model/test_rollout.py::"
            "test_user_substructure_about_the_bracket_is_moved_to_the_cr",
            "tests/service/test_api_forward_inverse.py::test_own_stiffness_is_used_as_given",
            "tests/model/test_pdl.py::test_cr_recovered_from_matrix_about_bracket",
            "tests/model/test_pdl.py::test_other_root_geometry_still_places_cr",
        ),
    ),
    Mutation(
        "ks-doubled",
        "the PDL film's shear stiffness ks doubled",
        (
            Edit(
                "solver/model/pdl.py",
                "ks = e / (2.0 * (1.0 + nu) * t)",
                "ks = 2.0 * e / (2.0 * (1.0 + nu) * t)",
            ),
        ),
        ("tests/model/test_pdl.py", "tests/model/test_parameters_by_hand.py"),
    ),
    Mutation(
        "compiled-tangent-perturbed",
        "the compiled tangent-linear library's derivatives scaled by 1 + 1e-4 (the virtual "
        "machine's untouched)",
        (
            Edit(
                "solver/forward/tangent.py",
                "    return Background(build(n_steps, nd, False))",
                "    f = build(n_steps, nd, False); i = [ca.MX.sym(f.name_in(k), f.sparsity_in(k))"
                " for k in range(f.n_in())]; o = f(*i); return Background(ca.Function(f.name(),"
                " i, [o[0], o[1] * (1.0 + 1e-4)], f.name_in(), f.name_out()))",
            ),
        ),
        (
            "tests/model/test_tangent.py::"
            "test_directional_derivatives_match_central_differences[True]",
        ),
        private_cache=True,
    ),
)


def _files() -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=ROOT,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return [f for f in out.splitlines() if (ROOT / f).is_file()]


def _copy(dest: Path) -> None:
    for name in _files():
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, target)


def _apply(dest: Path, edits: tuple[Edit, ...]) -> None:
    for edit in edits:
        path = dest / edit.path
        text = path.read_text()
        found = text.count(edit.old)
        if found != edit.count:
            raise SystemExit(f"{edit.path}: {edit.old!r} occurs {found} times, not {edit.count}")
        path.write_text(text.replace(edit.old, edit.new))


def _run_tests(
    dest: Path, tests: tuple[str, ...], private_cache: bool
) -> tuple[int, list[str], list[str]]:
    """(pytest exit code, failed test ids, errored test ids) of ``tests`` run in the copy
    ``dest``. An error (a fixture that broke) is not a catch: it is reported apart."""
    env = {**os.environ, "PYTHONPATH": str(dest)}
    if private_cache:
        env["LOOPBEND_BUILD_CACHE"] = str(dest / ".build-cache")
    cmd = [str(PYTHON), "-m", "pytest", "-q", "-rfE", "-p", "no:cacheprovider", *tests]
    proc = subprocess.run(cmd, cwd=dest, env=env, capture_output=True, text=True)
    failed = re.findall(r"^FAILED (\S+)", proc.stdout, flags=re.MULTILINE)
    errored = re.findall(r"^ERROR (\S+)", proc.stdout, flags=re.MULTILINE)
    if errored or proc.returncode not in (0, 1):
        sys.stdout.write(proc.stdout[-3000:] + proc.stderr[-3000:])
    return proc.returncode, failed, errored


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", help="mutation names to run (default: all)")
    parser.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    parser.add_argument("--keep", action="store_true", help="keep the temporary copies")
    args = parser.parse_args()
    chosen = [m for m in MUTATIONS if not args.only or m.name in args.only]
    rows = []
    if not args.no_baseline:
        tests = tuple(dict.fromkeys(t for m in chosen for t in m.tests))
        with tempfile.TemporaryDirectory(prefix="loopbend-baseline-") as tmp:
            _copy(Path(tmp))
            started = time.monotonic()
            code, failed, errored = _run_tests(Path(tmp), tests, private_cache=False)
            rows.append(("(none: baseline)", code, failed, errored, time.monotonic() - started))
            print(f"baseline: exit {code}, failed {failed or 'none'}, errors {errored or 'none'}")
    for mutation in chosen:
        tmp = tempfile.mkdtemp(prefix=f"loopbend-{mutation.name}-")
        try:
            _copy(Path(tmp))
            _apply(Path(tmp), mutation.edits)
            started = time.monotonic()
            code, failed, errored = _run_tests(Path(tmp), mutation.tests, mutation.private_cache)
            rows.append((mutation.name, code, failed, errored, time.monotonic() - started))
            print(f"{mutation.name}: exit {code}, failed {failed or 'NONE'}, errors {errored}")
        finally:
            if not args.keep:
                shutil.rmtree(tmp, ignore_errors=True)
    print("\n| mutation | caught | failing tests | errors | s |\n|---|---|---|---|---|")
    for name, code, failed, errored, seconds in rows:
        if name.startswith("("):
            caught = "passes" if code == 0 else "FAILS"
        else:
            caught = "yes" if failed else "NO"
        names = ", ".join(f.removeprefix("tests/") for f in failed) or "-"
        errors = ", ".join(f.removeprefix("tests/") for f in errored) or "-"
        print(f"| {name} | {caught} | {names} | {errors} | {seconds:.0f} |", flush=True)


if __name__ == "__main__":
    main()
