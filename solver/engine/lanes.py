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
"""

from __future__ import annotations

import re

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


def lane_function(source: str, name: str, lanes: int, c_name: str) -> str:
    """C code of ``c_name``: ``name``'s body over ``lanes`` interleaved points (see above)."""
    out = [_CLONES, f"static LOOPBEND_LANE_TARGETS void {c_name}(const casadi_real* restrict in0,"]
    out.append("    const casadi_real* restrict in1, casadi_real* restrict out0) {")
    out.append("  int l;")
    for line in _body(source, name):
        s = line.strip()
        if s.startswith("casadi_real ") and s.endswith(";"):
            names = [n.strip() for n in s[len("casadi_real ") : -1].split(",")]
            if not all(re.fullmatch(r"a\d+", n) for n in names):
                raise Unsupported(s)
            out.append("  casadi_real " + ", ".join(f"{n}[{lanes}]" for n in names) + ";")
            continue
        if s == "return 0;":
            continue
        match = _OUTPUT.fullmatch(s)
        if match:
            row, local = match.groups()
            out.append(f"  for (l=0; l<{lanes}; ++l) out0[{row}*{lanes}+l]={local}[l];")
            continue
        match = _ASSIGN.fullmatch(s)
        if match is None:
            raise Unsupported(s)
        target, expression = match.groups()
        expression = _INPUT.sub(lambda m: f"in{m.group(1)}[{m.group(2)}*{lanes}+l]", expression)
        if "arg" in expression or "res" in expression or "iw" in expression:
            raise Unsupported(s)
        if re.search(r"\bw\b", expression) or not _ALLOWED.fullmatch(expression):
            raise Unsupported(s)
        expression = _LOCAL.sub(r"\1[l]", expression)
        out.append(f"  for (l=0; l<{lanes}; ++l) {target}[l]={expression};")
    out.append("}")
    return "\n".join(out) + "\n"
