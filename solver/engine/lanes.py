"""CasADi's generated C code of a straight-line SX function, rewritten to run ``LANES`` points
at once (the same operations, element by element, which the C compiler turns into vector
instructions).

``lane_function(source, name, lanes, c_name)`` finds the body of ``name`` in the code that
``casadi.CodeGenerator`` wrote for it (``a12=(a3*a7);``, ``a4=arg[1]? arg[1][9] : 0;``,
``if (res[0]!=0) res[0][5]=a4;``, ...) and answers a C function
``void c_name(const casadi_real* in0, const casadi_real* in1, casadi_real* out0)`` whose
arrays hold ``lanes`` points element-interleaved (entry ``i`` of point ``l`` at
``i * lanes + l``). Every statement becomes a loop over the lanes with the same expression,
so each point gets exactly the operations, in the same order, that the scalar function
does: the numbers are the same bit for bit (IEEE arithmetic and the same ``libm`` calls;
built with ``-ffp-contract=off``, no fused multiply-adds). On x86-64 with glibc the function
is also built for AVX2 (``target_clones``), chosen at run time by the processor.

A function of two inputs and one output, dense, without calls to other functions. Anything
else in the body raises ``Unsupported``: the caller then keeps the scalar code.

``shared=(n0, n1)``: the first ``n0`` entries of ``in0`` and ``n1`` of ``in1`` are the same in
every lane (the caller's promise; read from lane 0). Every statement that depends on shared
entries alone then runs once, as scalar code, and its value serves every lane; the others
run on GCC vectors of the lanes (``+ - * /`` as whole-vector operations, anything else
lane by lane). Every local is assigned once (the generated code reuses its locals), and
the scalar statements come first, in their order, then the lanes' statements in theirs:
the same operations on the same operands, so the same numbers. For a tangent-linear step
whose lanes are directions (``solver.engine.tangents``) the value, with its ``libm`` calls,
runs once per call and only the directions' arithmetic in lanes.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Sequence

LANES = 4
"""Points per lane function call (four doubles fill one AVX2 register)."""

TESTED_CASADI = ("3.8",)
"""CasADi minor versions whose generated C this rewrite is tested on (``pyproject.toml`` pins
CasADi to them; ``tests/model/test_lanes_casadi.py`` fails on any other)."""


def tested_casadi(version: str) -> bool:
    """True if CasADi ``version`` (e.g. ``"3.8.2"``) is one of :data:`TESTED_CASADI`."""
    return ".".join(version.split(".")[:2]) in TESTED_CASADI


class Unsupported(ValueError):
    """The generated code has a form this rewrite does not know."""


_ASSIGN = re.compile(r"(a\d+)=(.*);")
_OUTPUT = re.compile(r"if \(res\[0\]!=0\) res\[0\]\[(\d+)\]=(a\d+);")
_INPUT = re.compile(r"arg\[([01])\]\? arg\[\1\]\[(\d+)\] : 0")
_LOCAL = re.compile(r"\b(a\d+)\b")
_ALLOWED = re.compile(r"[\w\s.+\-*/()<>=!&|?:,\[\]]*")

_CLONES = """#ifndef LOOPBEND_LANE_TARGETS
#if defined(__x86_64__) && defined(__GLIBC__) && defined(__has_attribute)
#if __has_attribute(target_clones)
#define LOOPBEND_LANE_TARGETS __attribute__((target_clones("avx2", "default")))
#endif
#endif
#endif
#ifndef LOOPBEND_LANE_TARGETS
#define LOOPBEND_LANE_TARGETS
#endif
"""
"""Where the processor's AVX2 copy comes from; ``-DLOOPBEND_LANE_TARGETS=`` builds the
baseline (SSE2 on x86-64) copy alone."""


def _body(source: str, name: str) -> list[str]:
    """The statement lines of the generated function ``name``."""
    head = re.search(
        r"/\* " + re.escape(name) + r":\(.*?\*/\nstatic int (casadi_f\d+)\(const casadi_real\*\* "
        r"arg, casadi_real\*\* res, casadi_int\* iw, casadi_real\* w, int mem\) \{\n(.*?)\n\}\n",
        source,
        re.S,
    )
    if head is None:
        raise Unsupported(f"no generated body of {name}")
    return head.group(2).splitlines()


def _statements(source: str, name: str) -> Iterator[tuple[str, str, Sequence[str]]]:
    """``name``'s statements as ``(line, kind, parts)``: ``"declare"`` with the locals'
    names, ``"output"`` with ``(row, local)``, ``"assign"`` with ``(target, expression)``;
    ``return 0;`` skipped, anything else Unsupported."""
    for line in _body(source, name):
        s = line.strip()
        if s.startswith("casadi_real ") and s.endswith(";"):
            names = [n.strip() for n in s[len("casadi_real ") : -1].split(",")]
            if not all(re.fullmatch(r"a\d+", n) for n in names):
                raise Unsupported(s)
            yield s, "declare", names
            continue
        if s == "return 0;":
            continue
        match = _OUTPUT.fullmatch(s)
        if match:
            yield s, "output", match.groups()
            continue
        match = _ASSIGN.fullmatch(s)
        if match is None:
            raise Unsupported(s)
        yield s, "assign", match.groups()


def _check(s: str, expression: str) -> None:
    """Unsupported unless ``expression`` (its inputs rewritten) reads no argument, result or
    work array and holds only the operators this rewrite knows."""
    if "arg" in expression or "res" in expression or "iw" in expression:
        raise Unsupported(s)
    if re.search(r"\bw\b", expression) or not _ALLOWED.fullmatch(expression):
        raise Unsupported(s)


def _head(c_name: str) -> list[str]:
    """The lane function's signature and its lane counter."""
    return [
        f"static LOOPBEND_LANE_TARGETS void {c_name}(const casadi_real* restrict in0,",
        "    const casadi_real* restrict in1, casadi_real* restrict out0) {",
        "  int l;",
    ]


def lane_function(
    source: str, name: str, lanes: int, c_name: str, shared: tuple[int, int] = (0, 0)
) -> str:
    """C code of ``c_name``: ``name``'s body over ``lanes`` interleaved points, the first
    ``shared`` entries of the two inputs the same in every lane (see above)."""
    if any(shared):
        return _shared_lane_function(source, name, lanes, c_name, shared)
    out = [_CLONES, *_head(c_name)]
    for s, kind, parts in _statements(source, name):
        if kind == "declare":
            out.append("  casadi_real " + ", ".join(f"{n}[{lanes}]" for n in parts) + ";")
            continue
        if kind == "output":
            row, local = parts
            out.append(f"  for (l=0; l<{lanes}; ++l) out0[{row}*{lanes}+l]={local}[l];")
            continue
        target, expression = parts
        expression = _INPUT.sub(lambda m: f"in{m.group(1)}[{m.group(2)}*{lanes}+l]", expression)
        _check(s, expression)
        expression = _LOCAL.sub(r"\1[l]", expression)
        out.append(f"  for (l=0; l<{lanes}; ++l) {target}[l]={expression};")
    out.append("}")
    return "\n".join(out) + "\n"


_LANE_INPUT = re.compile(r"in([01])\[(\d+)\*(\d+)\+l\]")
_OPERAND = re.compile(
    r"\ba\d+\b|in[01]\[\d+\*\d+(?:\+l)?\]|(?<![\w.])\d+\.?\d*(?:[eE][+-]?\d+)?(?![\w.])"
)
_ARITHMETIC = re.compile(r"[\s()+\-*/]*")
_VECTORS = """typedef casadi_real loopbend_lanes_t __attribute__((vector_size(LB_VECTOR_BYTES)));
#define LOOPBEND_LOAD(p) ({ loopbend_lanes_t v_; __builtin_memcpy(&v_, (p), sizeof v_); v_; })
"""
"""The lanes' vector type (``shared`` lane functions) and a load of one entry's lanes."""


def _shared_lane_function(
    source: str, name: str, lanes: int, c_name: str, shared: tuple[int, int]
) -> str:
    """``lane_function`` where the first ``shared`` entries of the inputs are the same in
    every lane (see the module docstring)."""
    current: dict[str, str] = {}  # generated local -> its C name now (scalar "_s", lanes "_v")
    versions: dict[str, int] = {}
    scalar_code: list[str] = []
    lane_code: list[str] = []
    outputs: list[str] = []

    def read(m: re.Match) -> str:
        k, i = int(m.group(1)), int(m.group(2))
        return f"in{k}[{i}*{lanes}]" if i < shared[k] else f"in{k}[{i}*{lanes}+l]"

    def fresh(target: str, kind: str) -> str:
        versions[target] = versions.get(target, -1) + 1
        current[target] = f"{target}_{kind}{versions[target]}"
        return current[target]

    for s, kind, parts in _statements(source, name):
        if kind == "declare":
            continue
        if kind == "output":
            row, local = parts
            if local not in current:
                raise Unsupported(s)
            value = current[local]
            if "_s" in value:
                outputs.append(f"  for (l=0; l<{lanes}; ++l) out0[{row}*{lanes}+l]={value};")
            else:
                outputs.append(f"  __builtin_memcpy(out0+{row}*{lanes}, &{value}, sizeof {value});")
            continue
        target, expression = parts
        inputs = [(int(m.group(1)), int(m.group(2))) for m in _INPUT.finditer(expression)]
        expression = _INPUT.sub(read, expression)
        _check(s, expression)
        locals_ = _LOCAL.findall(expression)
        if any(n not in current for n in locals_):
            raise Unsupported(s)
        once = all("_s" in current[n] for n in locals_) and all(i < shared[k] for k, i in inputs)
        if once:  # the same in every lane: computed once
            value = _LOCAL.sub(lambda m: current[m.group(1)], expression)
            scalar_code.append(f"  casadi_real {fresh(target, 's')}={value};")
            continue
        if _ARITHMETIC.fullmatch(_OPERAND.sub("", expression)):
            # + - * / of lanes and shared scalars: the same IEEE operation in every lane
            value = _LANE_INPUT.sub(r"LOOPBEND_LOAD(in\1+\2*\3)", expression)
            value = _LOCAL.sub(lambda m: current[m.group(1)], value)
            lane_code.append(f"  loopbend_lanes_t {fresh(target, 'v')}={value};")
            continue

        def lane_local(m: re.Match) -> str:
            c = current[m.group(1)]
            return c if "_s" in c else f"{c}[l]"

        value = _LOCAL.sub(lane_local, expression)
        new = fresh(target, "v")
        lane_code.append(f"  loopbend_lanes_t {new};")
        lane_code.append(f"  for (l=0; l<{lanes}; ++l) {new}[l]={value};")
    out = [_CLONES, _VECTORS.replace("LB_VECTOR_BYTES", str(8 * lanes)), *_head(c_name)]
    out += scalar_code + lane_code + outputs
    out.append("}")
    return "\n".join(out) + "\n"
