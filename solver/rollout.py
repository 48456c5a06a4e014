"""Forward rollout over the paper's remodelling steps as CasADi functions (MODEL.md 3.3-3.6).

Built once per process and step count, evaluated many times. Inputs of every function:
``params`` (the vector of ``solver.parameters``) and ``bends_rad`` = (tip_back, toe_in).

State (``STATE_NAMES``): ``u_cr`` (3, mm) displacement of the CR point, ``theta`` (3, rad)
accumulated small rotation vector, ``friction_prev_N`` (friction of the previous step).
The rollout starts from zero. One step:

1. arm ``e = e0 + theta x e0`` with ``e0 = r_b0 - r_cr0``; bracket ``r_b = r_cr0 + u_cr + e``.
2. wire compliance ``Cw(xb)``, ``xb = r_b[0]`` (closed form of ``solver.wire``; exactly a
   cubic in ``xb`` whose coefficients are computed once per evaluation, outside the steps);
   unloaded bent wire ``w0 = (xb,0,0) + beta x ((xb,0,0) - (a,0,-D))``.
3. per plane, contact loads on the wire (``solver.bracket.plane_loads``) with the axial
   load ``Fx = friction_prev`` and friction ``mu sum |N|`` over the four edge forces.
4. loads on the tooth at the bracket ``F_t = P unit((C0,0,0) - r_b) + (-friction, -Fy, -Fz)``,
   ``M_t = (0, -My, -Mz)``, moved to the CR: ``M_cr = M_t + e x F_t``.
5. ``dq = Kinv [F_t; M_cr]``; ``u_cr += dq[:3]``, ``theta += dq[3:]``.

Space closure: a step whose result would put the bracket against the loop
(``xb + W/2 >= a - D/2``) is not taken; the state stays frozen (finite, no NaN) and the
``closed`` output is 1 from that step on.

Per-step outputs (``OUTPUT_NAMES``, after the update): tip (deg, + mesial crown), rotation
(deg, + mesial-in = minus the rotation about z), bracket displacement mesial / buccal /
extrusion (mm, + occlusal), net mesial force ``F_t[0]`` (N), friction (N), closed (0/1).

Build: one SX step (about 400 instructions) on a constants vector computed once per
evaluation (``derived_function``); ``mapaccum`` over chunks of ``CHUNK_STEPS`` steps, nested
in a ``mapaccum`` over the chunks; cached per process and step count. With a C compiler on
the path the rollout is compiled (CasADi ``jit``, ``-O2``, in a private temporary
directory), else it runs on CasADi's virtual machine (``LOOPBEND_JIT=0`` forces the VM).
"""

from __future__ import annotations

import atexit
import logging
import math
import os
import shutil
import tempfile
from functools import lru_cache

import casadi as ca
import numpy as np

from solver import parameters as prm
from solver.bends import bend_rotation_rad, unloaded_offset_mm
from solver.bracket import friction_force, plane_loads
from solver.wire import flexibility_entries

STATE_NAMES = ("u_cr_x", "u_cr_y", "u_cr_z", "theta_x", "theta_y", "theta_z", "friction_prev_N")
N_STATE = 7
U_CR = slice(0, 3)
THETA = slice(3, 6)
FRICTION_PREV = 6

OUTPUT_NAMES = (
    "tip_deg",
    "rotation_deg",
    "mesial_mm",
    "buccal_mm",
    "extrusion_mm",
    "net_force_N",
    "friction_N",
    "closed",
)
N_OUTPUT = 8
TIP, ROTATION, MESIAL, BUCCAL, EXTRUSION, NET_FORCE, FRICTION, CLOSED = range(N_OUTPUT)

# Compliance entries the contact law needs: (row, column) of Cw, ordered
# xz plane (uz/Fz, uz/My, ry/My, uz/Fx, ry/Fx), then xy plane (uy/Fy, uy/Mz, rz/Mz, uy/Fx, rz/Fx).
COMPLIANCE_ENTRIES = (
    (2, 2), (2, 4), (4, 4), (2, 0), (4, 0),
    (1, 1), (1, 5), (5, 5), (1, 0), (5, 0),
)
CUBIC_OFFSET = 14
"""Index of the first cubic coefficient in the constants vector (after r_cr0 and 11 scalars)."""
_CUBIC_NODES = np.array([0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0])
_VANDERMONDE_INV = np.linalg.inv(np.vander(_CUBIC_NODES, 4, increasing=True))
_DEG = 180.0 / math.pi

_LOG = logging.getLogger(__name__)

JIT_ENV = "LOOPBEND_JIT"
"""Environment switch: ``0`` forces CasADi's virtual machine even when a compiler exists."""


def _cross(a: ca.SX, b: ca.SX) -> ca.SX:
    return ca.vertcat(
        a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]
    )


def _cubic_coefficients(p: ca.SX) -> tuple[list[ca.SX | None], ...]:
    """Per needed entry: coefficients ``(k0..k3)`` of ``Cw_ij(xb) = sum k_n xb^n``, or None.

    ``Cw`` is exactly cubic in ``xb`` (lever arms linear in ``xb``, straight length linear in
    ``xb``); interpolating the closed form at ``xb = a * (0, 1/3, 2/3, 1)`` recovers it.
    ``None`` marks an entry that is structurally zero (symmetry), dropped from the step.
    """
    geom = prm.wire_geometry(p)
    a = p[prm.LOOP_X]
    samples = [flexibility_entries(a * float(t), geom) for t in _CUBIC_NODES]
    out = []
    for i, j in COMPLIANCE_ENTRIES:
        values = ca.vertcat(*[ca.SX(s[i][j]) for s in samples])
        if all(values[k].is_zero() for k in range(4)):
            out.append(None)
            continue
        in_t = ca.mtimes(ca.DM(_VANDERMONDE_INV), values)
        out.append([in_t[0], in_t[1] / a, in_t[2] / (a * a), in_t[3] / (a * a * a)])
    return tuple(out)


def _horner(coeffs: list[ca.SX] | None, x: ca.SX) -> ca.SX | float:
    if coeffs is None:
        return 0.0
    return coeffs[0] + x * (coeffs[1] + x * (coeffs[2] + x * coeffs[3]))


@lru_cache(maxsize=1)
def _layout() -> tuple[ca.Function, ca.Function, ca.Function]:
    """(derived, step, step Jacobian): per-evaluation constants, the lean step on them, and
    the Jacobian of the (unfrozen) step map with respect to the state."""
    p = ca.SX.sym("params", prm.N_PARAMS)
    bends = ca.SX.sym("bends_rad", prm.N_BENDS)
    cubics = _cubic_coefficients(p)
    kept = [k for k, c in enumerate(cubics) if c is not None]

    r_cr0 = p[prm.R_CR0]
    tip_back, toe_in = bends[prm.TIP_BACK], bends[prm.TOE_IN]
    scalars = [
        p[prm.LOOP_X],
        tip_back,
        toe_in,
        p[prm.PLAY_Y],
        p[prm.PLAY_Z],
        p[prm.WIDTH],
        p[prm.MU],
        p[prm.FORCE],
        p[prm.CLAMP_X],
        prm.closure_limit_mm(p),
        p[prm.LOOP_D],
    ]
    assert 3 + len(scalars) == CUBIC_OFFSET
    derived_expr = ca.vertcat(
        r_cr0, *scalars, *[ca.vertcat(*cubics[k]) for k in kept], p[prm.KINV]
    )
    derived = ca.Function("rollout_constants", [p, bends], [derived_expr], ["params", "bends_rad"],
                          ["constants"])

    # The step works on the derived constants only.
    q = ca.SX.sym("constants", derived_expr.shape[0])
    x = ca.SX.sym("state", N_STATE)
    r0 = q[0:3]
    a, tb, ti, play_y, play_z, width, mu, force, c0, limit, diameter = (
        q[3 + k] for k in range(11)
    )
    base = CUBIC_OFFSET
    coeffs: list[list[ca.SX] | None] = [None] * len(COMPLIANCE_ENTRIES)
    for n, k in enumerate(kept):
        coeffs[k] = [q[base + 4 * n + m] for m in range(4)]
    kinv = ca.reshape(q[base + 4 * len(kept):], 6, 6).T  # row-major in the vector

    u, theta, f_prev = x[U_CR], x[THETA], x[FRICTION_PREV]
    e0 = -r0
    e = e0 + _cross(theta, e0)
    rb = r0 + u + e
    xb = rb[0]
    czz, czr, crr, czx, crx, cyy, cyr, crr_z, cyx, crzx = (_horner(c, xb) for c in coeffs)
    beta = bend_rotation_rad(tb, ti)
    w0 = unloaded_offset_mm(xb, a, diameter, beta)  # + (xb, 0, 0); only y and z are used
    d_y, d_z = rb[1] - w0[1], rb[2] - w0[2]
    psi_y, psi_z = theta[1] - beta[1], theta[2] - beta[2]
    f_z, m_y = plane_loads(d_z, psi_y, play_y, f_prev, czz, czr, crr, czx, crx)
    f_y, m_z = plane_loads(d_y, psi_z, play_z, f_prev, cyy, cyr, crr_z, cyx, crzx)
    friction = friction_force(f_y, m_z, f_z, m_y, width, mu)

    towards = ca.vertcat(c0 - xb, -rb[1], -rb[2])
    pull = force / ca.sqrt(ca.sumsqr(towards))
    f_t = pull * towards + ca.vertcat(-friction, -f_y, -f_z)
    m_cr = ca.vertcat(0.0, -m_y, -m_z) + _cross(e, f_t)
    dq = ca.mtimes(kinv, ca.vertcat(f_t, m_cr))
    # Closure check on the candidate bracket x; a closing step is not taken (blend by 0/1).
    th_y, th_z = theta[1] + dq[4], theta[2] + dq[5]
    xb_new = r0[0] + u[0] + dq[0] + e0[0] + th_y * e0[2] - th_z * e0[1]
    closed = xb_new >= limit
    taken = 1.0 - closed
    u_kept = u + taken * dq[0:3]
    theta_kept = theta + taken * dq[3:6]
    friction_kept = f_prev + taken * (friction - f_prev)
    x_next = ca.vertcat(u_kept, theta_kept, friction_kept)
    rb_kept = r0 + u_kept + e0 + _cross(theta_kept, e0)
    y = ca.vertcat(
        _DEG * theta_kept[1], -_DEG * theta_kept[2], rb_kept, f_t[0], friction, closed
    )
    step = ca.Function("rollout_step", [x, q], [x_next, y], ["state", "constants"],
                       ["state_next", "outputs"])
    candidate = ca.vertcat(u + dq[0:3], theta + dq[3:6], friction)
    step_jac = ca.Function("rollout_step_jacobian", [x, q], [ca.jacobian(candidate, x)],
                           ["state", "constants"], ["jacobian"])
    return derived, step, step_jac


def derived_function() -> ca.Function:
    """``(params, bends_rad) -> constants``: everything of a step that is not state."""
    return _layout()[0]


def step_function() -> ca.Function:
    """``(state, constants) -> (state_next, outputs)``, the SX step."""
    return _layout()[1]


def overshoot_factor(params: np.ndarray, bends_rad: np.ndarray, state: np.ndarray) -> float:
    """Largest ``|lambda|`` over the eigenvalues with negative real part of the step map's
    Jacobian at ``state`` (0 if none).

    The paper's step rule is an explicit iteration ``x += K^-1 f(x)``; it is stable only while
    no mode overshoots by more than its own size. A value above 1 means that the steps
    diverge (a PDL far too soft for the wire): the run has no physical meaning.
    """
    derived, _, step_jac = _layout()
    jac = step_jac(state, derived(params, bends_rad)).full()
    eig = np.linalg.eigvals(jac)
    negative = eig[eig.real < 0.0]
    return float(np.abs(negative).max()) if negative.size else 0.0


def jit_available() -> bool:
    """True when a C compiler is on the path and the ``LOOPBEND_JIT`` switch is not ``0``."""
    if os.environ.get(JIT_ENV, "1") == "0":
        return False
    return shutil.which("gcc") is not None or shutil.which("cc") is not None


_JIT_DIRS: dict[int, str] = {}
_JIT_PREFIX = "loopbend-jit-"


def _sweep_stale_jit_directories() -> None:
    """Remove build directories left by processes of this package that no longer exist."""
    root = tempfile.gettempdir()
    for name in os.listdir(root):
        if not name.startswith(_JIT_PREFIX):
            continue
        pid_text = name[len(_JIT_PREFIX):].split("-", 1)[0]
        if not pid_text.isdigit():
            continue
        try:
            os.kill(int(pid_text), 0)
        except ProcessLookupError:
            shutil.rmtree(os.path.join(root, name), ignore_errors=True)
        except OSError:
            pass  # exists (another user's process) or not ours to judge


def _jit_directory() -> str:
    """A private temporary directory of this process for compiled code (removed at exit).

    Named after the process id, so that directories of killed processes (no exit handler)
    are swept by the next process that compiles.
    """
    pid = os.getpid()
    if pid not in _JIT_DIRS:
        _sweep_stale_jit_directories()
        path = tempfile.mkdtemp(prefix=f"{_JIT_PREFIX}{pid}-")
        _JIT_DIRS[pid] = path

        def _remove(owner: int = pid, target: str = path) -> None:
            if os.getpid() == owner:  # forked children inherit the handler: not theirs
                shutil.rmtree(target, ignore_errors=True)

        atexit.register(_remove)
    return _JIT_DIRS[pid]


def _jit_options() -> dict:
    """Function options for compiled evaluation with the system C compiler (``-O2``)."""
    compiler = "gcc" if shutil.which("gcc") else "cc"
    directory = _jit_directory()
    return {
        "jit": True,
        "compiler": "shell",
        "jit_cleanup": False,  # the whole directory goes at exit
        "jit_name": "loopbend",
        "jit_options": {
            "compiler": compiler,
            "flags": ["-O2"],
            "verbose": False,
            "cleanup": False,
            "directory": directory + os.sep,
        },
    }


_COMPILED: set[str] = set()


def build_function(name: str, inputs: list, outputs: list, names: tuple,
                   compiled: bool) -> ca.Function:
    """A CasADi function, compiled with the system C compiler when asked (VM on failure)."""
    if compiled:
        try:
            f = ca.Function(name, inputs, outputs, *names, _jit_options())
        except RuntimeError as exc:
            _LOG.warning("compiling %s failed, using the virtual machine: %s", name, exc)
        else:
            _COMPILED.add(name)
            return f
    return ca.Function(name, inputs, outputs, *names)


def is_compiled(function: ca.Function) -> bool:
    """True when ``function`` was built here as compiled code."""
    return function.name() in _COMPILED


CHUNK_STEPS = 100
"""Steps per inner ``mapaccum``: the constants are broadcast per chunk, not per step, so the
work memory grows by ~15 doubles per step instead of ~180."""


@lru_cache(maxsize=4)
def _chunk_function(chunk: int) -> ca.Function:
    """``(state, constants) -> (state after chunk steps, the chunk's outputs as one column)``."""
    _, step, _ = _layout()
    x = ca.MX.sym("state", N_STATE)
    q = ca.MX.sym("constants", step.size1_in(1))
    states, outputs = step.mapaccum("rollout_chunk_steps", chunk)(x, q)
    return ca.Function("rollout_chunk", [x, q], [states[:, -1], ca.vec(outputs)],
                       ["state", "constants"], ["state_end", "outputs"])


def _symbolic_rollout(n_steps: int) -> tuple[ca.MX, ca.MX, ca.MX, ca.MX]:
    """Symbols (params, bends) and expressions (final state, outputs 8 x n_steps)."""
    if n_steps < 1:
        raise ValueError(f"n_steps must be >= 1, got {n_steps}")
    derived, step, _ = _layout()
    p = ca.MX.sym("params", prm.N_PARAMS)
    bends = ca.MX.sym("bends_rad", prm.N_BENDS)
    q = derived(p, bends)
    chunk = min(n_steps, CHUNK_STEPS)
    n_chunks, rest = divmod(n_steps, chunk)
    x = ca.MX(ca.DM.zeros(N_STATE))
    pieces = []
    if n_chunks:  # constants broadcast over the chunks (and, inside, over the steps)
        ends, outs = _chunk_function(chunk).mapaccum("rollout_chunks", n_chunks)(x, q)
        x = ends[:, -1]
        pieces.append(ca.reshape(outs, N_OUTPUT, chunk * n_chunks))
    if rest:
        states, outs = step.mapaccum("rollout_tail", rest)(x, q)
        x = states[:, -1]
        pieces.append(outs)
    return p, bends, x, ca.horzcat(*pieces)


_HOT_STEP_COUNTS: set[int] = set()
_SEEN_STEP_COUNTS: dict[int, int] = {}


def mark_hot(n_steps: int) -> None:
    """Compile the functions for ``n_steps`` from now on (e.g. the default, at start-up)."""
    _HOT_STEP_COUNTS.add(int(n_steps))


def note_request(n_steps: int) -> None:
    """Count a request for ``n_steps``; the second one makes the step count hot."""
    n_steps = int(n_steps)
    if n_steps in _HOT_STEP_COUNTS:
        return
    if n_steps in _SEEN_STEP_COUNTS or len(_SEEN_STEP_COUNTS) < 4096:
        _SEEN_STEP_COUNTS[n_steps] = _SEEN_STEP_COUNTS.get(n_steps, 0) + 1
        if _SEEN_STEP_COUNTS[n_steps] >= 2:
            _HOT_STEP_COUNTS.add(n_steps)


def should_compile(n_steps: int) -> bool:
    """Compile only hot step counts (the default, and any asked for twice): compiling costs
    about 0.35 s, a first run of a new step count on the virtual machine about 2 ms."""
    return jit_available() and int(n_steps) in _HOT_STEP_COUNTS


def rollout_function(n_steps: int, compiled: bool | None = None) -> ca.Function:
    """``(params, bends_rad) -> (final_state (7,), outputs (8, n_steps))``.

    Differentiable in both inputs. ``compiled`` None: :func:`should_compile`. Built once
    per process, step count and mode (cached); compilation falls back to the virtual
    machine when it fails.
    """
    return _rollout(int(n_steps), should_compile(n_steps) if compiled is None else bool(compiled))


@lru_cache(maxsize=16)
def _rollout(n_steps: int, compiled: bool) -> ca.Function:
    p, bends, final, outputs = _symbolic_rollout(n_steps)
    name = f"rollout_{n_steps}" + ("_c" if compiled else "")
    names = (["params", "bends_rad"], ["final_state", "outputs"])
    return build_function(name, [p, bends], [final, outputs], names, compiled)


@lru_cache(maxsize=16)
def final_angles_function(n_steps: int) -> ca.Function:
    """``(params, bends_rad) -> angles (2,)``: final (tip_rad, rotation_rad), reported signs.

    Tip = theta_y (+ mesial crown), rotation = -theta_z (+ mesial-in). Virtual machine
    (no compilation), so that ``jacobian()`` and ``nlpsol`` work on it directly.
    """
    p, bends, final, _ = _symbolic_rollout(int(n_steps))
    angles = ca.vertcat(final[THETA][1], -final[THETA][2])
    return ca.Function(f"final_angles_{n_steps}", [p, bends], [angles], ["params", "bends_rad"],
                       ["angles"])


def final_angles_jacobian_function(n_steps: int, compiled: bool | None = None) -> ca.Function:
    """``(params, bends_rad) -> (angles (2,), d angles / d bends (2x2))`` by AD.

    Compiled like :func:`rollout_function`; cached per process, step count and mode.
    """
    return _angles_jacobian(int(n_steps),
                            should_compile(n_steps) if compiled is None else bool(compiled))


@lru_cache(maxsize=16)
def _angles_jacobian(n_steps: int, compiled: bool) -> ca.Function:
    f = final_angles_function(n_steps)
    p = ca.MX.sym("params", prm.N_PARAMS)
    bends = ca.MX.sym("bends_rad", prm.N_BENDS)
    angles = f(p, bends)
    jac = ca.jacobian(angles, bends)
    name = f"final_angles_jac_{n_steps}" + ("_c" if compiled else "")
    names = (["params", "bends_rad"], ["angles", "jacobian"])
    return build_function(name, [p, bends], [angles, jac], names, compiled)


def run(params: np.ndarray, bends_rad: np.ndarray, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Numeric rollout: (final_state (7,), outputs (n_steps, 8)) as NumPy arrays."""
    final, outputs = rollout_function(n_steps)(params, bends_rad)
    return final.full().ravel(), outputs.full().T
