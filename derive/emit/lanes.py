"""Lane kernels: the C source of per-case SX functions evaluated on LANES cases at once.

:func:`lane_source` translates the C that CasADi's code generator writes for a
plain scalar SX function into a kernel that evaluates a whole batch, LANES
cases per pass, with a finiteness test of every input and output.  It runs
here, at emission (``make regenerate-equations``): :func:`emit_lanes` writes
the kernels of the closed forms the runtime batches (``contact()``,
``latch()``) and of the compiled input checks of :mod:`docking.model.validate`
into ``generated/c/``, and the runtime (:mod:`docking.engine.compiled`) only
compiles and loads that committed C.  The kernel of a function performs the
same IEEE operations in the same order per case as the CasADi virtual machine,
so the numbers are the VM's, bit for bit.

Each kernel exports ``long long NAME(n, in, in_stride, out, out_stride)`` and
``const long long NAME_ports[]`` (the number of input and output ports, then
each port's size), from which the runtime learns the ports.
"""

from __future__ import annotations

import re
import string
from collections.abc import Callable

import casadi as ca

#: Cases evaluated together by a lane kernel: every operation of the per-case
#: code runs on LANES cases at once, as one operation on GCC vector types
#: (SIMD; per-lane loops where a statement has no vector form), the same IEEE
#: operations in the same order per case, so the numbers are the VM's.
LANES = 4

#: Independent sums of the finiteness test: one running sum would chain every
#: input and output through the FP adder's latency; four break the chain.  The
#: vector form sums the numbers themselves (one add each: a NaN or inf makes the
#: sum NaN or inf, so its case is flagged); the sum of finite numbers can
#: overflow only near DBL_MAX, and such a case, flagged too, is then decided by
#: the caller's own checks, as any flagged case is.  The per-lane fallback sums
#: x * 0 (NaN just for NaN and inf).
_LANE_SUMS = 4

_LANE_STATEMENT = re.compile(r"^a(\d+)=(.*);$")
_LANE_INPUT = re.compile(r"^a(\d+)=arg\[(\d+)\]\? arg\[\2\]\[(\d+)\] : 0;$")
_LANE_OUTPUT = re.compile(r"^if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=a(\d+);$")
_LANE_VAR = re.compile(r"\ba(\d+)\b")
#: Names the per-case code may use (as the casadi code generator spells them).
_LANE_WORDS = {
    *("casadi_sq", "casadi_fabs", "casadi_fmax", "casadi_fmin", "sqrt"),
    *("casadi_nan", "casadi_inf"),
}
_LANE_PREAMBLE = """#include <math.h>
#include <string.h>
#define W {lanes}
#define casadi_nan NAN
#define casadi_inf INFINITY
/* 4 doubles, and their bit patterns, for the vector form */
typedef double V __attribute__((vector_size(32)));
typedef long long M __attribute__((vector_size(32)));
static const V ZERO = {{0., 0., 0., 0.}};
static const M ONE_BITS = {{0x3ff0000000000000LL, 0x3ff0000000000000LL,
                           0x3ff0000000000000LL, 0x3ff0000000000000LL}};
static const M ABS_BITS = {{0x7fffffffffffffffLL, 0x7fffffffffffffffLL,
                           0x7fffffffffffffffLL, 0x7fffffffffffffffLL}};
/* a comparison's mask (-1 or 0 per lane) as the 1.0 or 0.0 of C's int-to-double */
#define TRUTH(mask) ((V)((mask) & ONE_BITS))
#define NONZERO(x) ((x) != ZERO)
/* IEEE's correctly rounded square root of every lane: sqrtpd (SSE2, two lanes per
   instruction) where there is one, without the errno test of sqrt(); the same numbers */
#if defined(__SSE2__) && defined(__GNUC__) && !defined(__clang__)
typedef double V2 __attribute__((vector_size(16)));
static inline V VSQRT(V x) {{
  V2 lo = __builtin_ia32_sqrtpd((V2){{x[0], x[1]}}), hi = __builtin_ia32_sqrtpd((V2){{x[2], x[3]}});
  return (V){{lo[0], lo[1], hi[0], hi[1]}};
}}
#else
static inline V VSQRT(V x) {{ return (V){{sqrt(x[0]), sqrt(x[1]), sqrt(x[2]), sqrt(x[3])}}; }}
#endif
static inline double casadi_sq(double x) {{ return x * x; }}
static inline double casadi_fabs(double x) {{ return fabs(x); }}
/* fmax/fmin semantics (a NaN argument loses), in a form the compiler vectorises */
static inline double casadi_fmax(double x, double y) {{ return (x >= y || y != y) ? x : y; }}
static inline double casadi_fmin(double x, double y) {{ return (x <= y || y != y) ? x : y; }}
"""


_V = r"a(\d+)"
#: A literal as casadi's code generator writes one inside an expression.
_C = r"(-?\d+\.\d*(?:e[-+]?\d+)?)"
_LOGIC = re.compile(rf"^\({_V}(&&|\|\|)a(\d+)\)$")
_NOT = re.compile(rf"^\(!{_V}\)$")
#: Right-hand sides whose value is 1.0 or 0.0 (a truth value) in every lane.
_TRUTH_VALUED = re.compile(rf"^\((?:{_V}(?:<|<=|==|!=|&&|\|\|)a\d+|!a\d+)\)$")
_SELECT = re.compile(rf"^\({_V}\?a(\d+):0\)$")
#: casadi's SX statements (right-hand sides) and their vector forms.
_VECTOR_FORMS: list[tuple[re.Pattern, Callable[..., str]]] = [
    (re.compile(rf"^\({_V}([-+*/])a(\d+)\)$"), lambda x, op, y: f"a{x} {op} a{y}"),
    (
        re.compile(rf"^\({_C}([-+*/]){_V}\)$"),
        lambda c, op, x: f"(V){{{c}, {c}, {c}, {c}}} {op} a{x}",
    ),
    (
        re.compile(rf"^\({_V}([-+*/]){_C}\)$"),
        lambda x, op, c: f"a{x} {op} (V){{{c}, {c}, {c}, {c}}}",
    ),
    (re.compile(rf"^\({_V}(<|<=|==|!=)a(\d+)\)$"), lambda x, op, y: f"TRUTH(a{x} {op} a{y})"),
    (_LOGIC, lambda x, op, y: f"TRUTH(NONZERO(a{x}) {op[0]} NONZERO(a{y}))"),
    (_NOT, lambda x: f"TRUTH(a{x} == ZERO)"),
    (re.compile(rf"^\(-{_V}\)$"), lambda x: f"-a{x}"),
    (re.compile(rf"^{_V}$"), lambda x: f"a{x}"),
    (_SELECT, lambda c, x: f"(V)(NONZERO(a{c}) & (M)a{x})"),
    (re.compile(rf"^casadi_sq\({_V}\)$"), lambda x: f"a{x} * a{x}"),
    (re.compile(rf"^casadi_fabs\({_V}\)$"), lambda x: f"(V)((M)a{x} & ABS_BITS)"),
    # sqrt is correctly rounded (IEEE): lane by lane it is the VM's, bit for bit
    (re.compile(rf"^sqrt\({_V}\)$"), lambda x: f"VSQRT(a{x})"),
    (
        re.compile(rf"^casadi_fmax\({_V},a(\d+)\)$"),
        lambda x, y: (
            f"(V)((((a{x} >= a{y}) | (a{y} != a{y})) & (M)a{x})"
            f" | (~((a{x} >= a{y}) | (a{y} != a{y})) & (M)a{y}))"
        ),
    ),
    (
        re.compile(rf"^casadi_fmin\({_V},a(\d+)\)$"),
        lambda x, y: (
            f"(V)((((a{x} <= a{y}) | (a{y} != a{y})) & (M)a{x})"
            f" | (~((a{x} <= a{y}) | (a{y} != a{y})) & (M)a{y}))"
        ),
    ),
    (
        re.compile(r"^(-?\d+\.\d*(?:e[-+]?\d+)?|casadi_nan|casadi_inf)$"),
        lambda c: f"(V){{{c}, {c}, {c}, {c}}}",
    ),
]


def _vector_rhs(rhs: str, what: str, truths: set[str] | frozenset[str] = frozenset()) -> str:
    """One right-hand side of casadi's SX code in the vector form.

    ``truths`` are the variables that hold a truth value (1.0 or 0.0) at this
    point: logic on them is done on the bits (1.0 & 1.0 is 1.0, 1.0 & 0.0 is
    0.0), one operation instead of two tests and two masks."""
    if (m := _LOGIC.match(rhs)) and m.group(1) in truths and m.group(3) in truths:
        x, op, y = m.groups()
        return f"(V)((M)a{x} {op[0]} (M)a{y})"
    if (m := _NOT.match(rhs)) and m.group(1) in truths:
        return f"(V)((M)a{m.group(1)} ^ ONE_BITS)"
    for pattern, form in _VECTOR_FORMS:
        if m := pattern.match(rhs):
            return form(*m.groups())
    raise UnsupportedFunction(f"{what}: no vector form for {rhs!r}")


class UnsupportedFunction(ValueError):
    """The function's generated C is not plain per-case scalar code."""


def lane_source(fn: ca.Function, name: str, lanes: int = LANES, vector: bool = True) -> str:
    """C source of ``long long name(n, in, in_stride, out, out_stride)``.

    ``in[k]`` points to ``n`` cases of input port k, case i at
    ``in[k] + i * in_stride[k]`` (stride 0: one case for all); outputs alike.
    The kernel evaluates ``fn`` on every case, LANES cases at a time (the
    last block padded with copies of the last case) and returns the index of
    the first case with a non-finite input or output, or -1 (a case whose
    numbers, all finite, sum beyond DBL_MAX is flagged too: see
    :data:`_LANE_SUMS`; every caller then checks the batch itself).

    With ``vector`` (and LANES = 4) every operation is written on GCC vector
    types (4 doubles: the same IEEE operations lane by lane, explicitly SIMD);
    a statement outside that small grammar falls back to per-lane loops, which
    the compiler may or may not vectorise.  When every input holds ``n`` packed
    cases (the usual batch) the loop runs a copy of the block whose input
    strides are compile-time constants; any other layout, a copy that reads them.

    The vector form moves memory in whole vectors where it can (a closed form
    on a long batch is bound by memory traffic, not arithmetic): a packed
    input port of 1 or 3 numbers is read as whole vectors, transposed in
    registers (:data:`_PACKED_LOADS`), a packed output port of 1 or 3 numbers
    written so (:data:`_PACKED_STORES`), and every input is prefetched
    :data:`PREFETCH_BLOCKS` blocks ahead.  Only loads and stores change: the
    arithmetic, and so every number, is the same.
    """
    if vector and lanes == 4:
        try:
            return _lane_source(fn, name, lanes, True)
        except UnsupportedFunction:
            pass
    return _lane_source(fn, name, lanes, False)


def _lane_source(fn: ca.Function, name: str, lanes: int, vector: bool) -> str:
    src = _source(fn)
    head = "static int casadi_f0("
    if head not in src or "casadi_f1" in src:
        raise UnsupportedFunction(f"{fn.name()}: not a single SX function")
    body = src[src.index(head) :]
    body = body[body.index("{") + 1 : body.index("\n  return 0;\n}")]
    sizes_in = [fn.nnz_in(k) for k in range(fn.n_in())]
    sizes_out = [fn.nnz_out(k) for k in range(fn.n_out())]
    for k in range(fn.n_in()):
        if not fn.sparsity_in(k).is_dense():
            raise UnsupportedFunction(f"{fn.name()}: sparse input {k}")
    for k in range(fn.n_out()):
        if not fn.sparsity_out(k).is_dense():
            raise UnsupportedFunction(f"{fn.name()}: sparse output {k}")
    names: set[str] = set()
    lines: list[str] = []
    tested = 0  # how many values the finiteness test has summed so far
    truths: set[str] = set()  # the variables holding a truth value (1.0 or 0.0) now
    loop = "for (l = 0; l < W; l++) "
    ports_in: set[int] = set()  # the ports the body reads and writes
    ports_out: set[int] = set()
    held: dict[str, dict[int, str]] = {}  # output entries held for a packed store
    loaded: set[str] = set()  # input ports read in one piece so far
    for raw in body.strip().splitlines():
        line = raw.strip()
        if line.startswith("casadi_real "):
            names.update(x.strip() for x in line[len("casadi_real ") : -1].split(","))
            continue
        if m := _LANE_INPUT.match(line):
            var, port, j = m.groups()
            # a non-finite input flags its case as a non-finite output does (it
            # makes the case's sum NaN or inf): a caller need not scan the inputs first
            z = f"z{tested % _LANE_SUMS}"
            tested += 1
            truths.discard(var)
            if vector:
                ports_in.add(int(port))
                size = sizes_in[int(port)]
                if size in _PACKED_LOADS:
                    # the port's W cases read in one piece at its first use
                    if port not in loaded:
                        loaded.add(port)
                        parts = ", ".join(f"r{port}_{k}" for k in range(size))
                        lines.append(f"LOAD{size}(q{port}, s{port}, {parts});")
                    lines.append(f"a{var} = r{port}_{j};")
                else:
                    lanes_ = ", ".join(
                        f"q{port}[{_lane_offset(k, f's{port}')}{j}]" for k in range(4)
                    )
                    lines.append(f"a{var} = (V){{{lanes_}}};")
                lines.append(f"{z} += a{var};")
            else:
                ports_in.add(int(port))
                lines.append(f"{loop}a{var}[l] = q{port}[l * s{port} + {j}];")
                lines.append(f"{loop}{z}[l] += a{var}[l] * 0.;")
            continue
        if m := _LANE_OUTPUT.match(line):
            port, j, var = m.groups()
            ports_out.add(int(port))
            size = sizes_out[int(port)]
            if vector and size in _PACKED_STORES:
                # held until the port's last entry, then stored in one piece
                held.setdefault(port, {})[int(j)] = f"w{port}_{j}"
                lines.append(f"w{port}_{j} = a{var};")
                if len(held[port]) == size:
                    parts = ", ".join(held[port][k] for k in range(size))
                    lines.append(f"STORE{size}(o{port}, t{port}, {parts});")
            elif vector:
                lines.extend(
                    f"o{port}[{_lane_offset(k, f't{port}')}{j}] = a{var}[{k}];" for k in range(4)
                )
            else:
                lines.append(f"{loop}o{port}[l * t{port} + {j}] = a{var}[l];")
            z = f"z{tested % _LANE_SUMS}"
            tested += 1
            lines.append(f"{z} += a{var};" if vector else f"{loop}{z}[l] += a{var}[l] * 0.;")
            continue
        m = _LANE_STATEMENT.match(line)
        if m is None:
            raise UnsupportedFunction(f"{fn.name()}: unexpected statement {line!r}")
        words = set(re.findall(r"\b[A-Za-z_]\w*", m.group(2)))
        if not all(_LANE_VAR.fullmatch(x) or x in _LANE_WORDS for x in words):
            raise UnsupportedFunction(f"{fn.name()}: unsupported operation in {line!r}")
        var, rhs = m.groups()
        if vector:
            lines.append(f"a{var} = {_vector_rhs(rhs, fn.name(), truths)};")
        else:
            rhs_ = _LANE_VAR.sub(lambda v: f"a{v.group(1)}[l]", rhs)
            lines.append(f"{loop}a{var}[l] = {rhs_};")
        # straight-line code: a variable holds what it was last given
        sel = _SELECT.match(rhs)
        if (
            _TRUTH_VALUED.match(rhs)
            or (sel is not None and sel.group(2) in truths)
            or rhs in ("0.", "1.")
            or ((copy := _LANE_VAR.fullmatch(rhs)) is not None and copy.group(1) in truths)
        ):
            truths.add(var)
        else:
            truths.discard(var)
    n_in, n_out = len(sizes_in), len(sizes_out)
    if vector:
        lines_pre = _PACKED_STORE_MACROS + _PACKED_LOAD_MACROS
    else:
        lines_pre = ""
    return _LANE_TEMPLATE.substitute(
        function=fn.name(),
        preamble=_LANE_PREAMBLE.format(lanes=lanes) + lines_pre,
        n_in=n_in,
        n_out=n_out,
        size_in=", ".join(map(str, sizes_in)),
        size_out=", ".join(map(str, sizes_out)),
        off_in=", ".join(str(sum(sizes_in[:k])) for k in range(n_in)),
        off_out=", ".join(str(sum(sizes_out[:k])) for k in range(n_out)),
        total_in=max(sum(sizes_in), 1),
        total_out=max(sum(sizes_out), 1),
        decl=(
            ""
            if not names
            else "  V "
            + ", ".join(
                [
                    *sorted(names),
                    *(w for h in held.values() for w in h.values()),
                    *(f"r{p}_{k}" for p in sorted(loaded) for k in range(sizes_in[int(p)])),
                ]
            )
            + ";"
            if vector
            else f"  double {', '.join(f'{v}[W]' for v in sorted(names))};"
        ),
        zdecl=(
            f"V {', '.join(f'z{k} = ZERO' for k in range(_LANE_SUMS))}, z;"
            if vector
            else f"double {', '.join(f'z{k}[W] = {{0}}' for k in range(_LANE_SUMS))}, z[W];"
        ),
        zsum=(
            f"z = {' + '.join(f'z{k}' for k in range(_LANE_SUMS))};"
            if vector
            else f"{loop}z[l] = {' + '.join(f'z{k}[l]' for k in range(_LANE_SUMS))};"
        ),
        body="\n".join(
            f"  {x}"
            for x in [
                *_port_pointers(ports_in, ports_out),
                *(_prefetches(ports_in, sizes_in) if vector else []),
                *lines,
            ]
        ),
        name=name,
        n_ports=2 + n_in + n_out,
    )


_LANE_TEMPLATE = string.Template(
    """/* lane kernel of ${function}: generated by derive.emit.lanes -- do not edit.
   Regenerate with `make regenerate-equations`. */
${preamble}
static const long long size_in[${n_in}] = {${size_in}};
static const long long size_out[${n_out}] = {${size_out}};
static const long long off_in[${n_in}] = {${off_in}};
static const long long off_out[${n_out}] = {${off_out}};

/* W cases from i0; returns the first case with a non-finite input or output (or
   whose numbers sum beyond DBL_MAX), or -1 */
static inline __attribute__((always_inline)) long long block(
    const double* const* in, const long long* st,
    double* const* out, const long long* ost, long long i0) {
  int l;
  ${zdecl}
${decl}
${body}
  ${zsum}
  for (l = 0; l < W; l++) if (z[l] * 0. != z[l] * 0.) return i0 + l;
  return -1;
}

/* SIMD variants chosen at load time where the toolchain supports it */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
__attribute__((target_clones("avx2", "default")))
#endif
long long ${name}(long long n, const double* const* in, const long long* st,
    double* const* out, const long long* ost) {
  long long i, bad = -1, whole = n - n % W;
  int k0, dense = 1;
  for (k0 = 0; k0 < ${n_in}; k0++) dense &= st[k0] == size_in[k0];
  if (dense)  /* every input n cases, packed: its strides are compile-time constants */
    for (i = 0; i < whole; i += W) {
      long long b = block(in, size_in, out, ost, i);
      if (b >= 0 && bad < 0) bad = b;
    }
  else
    for (i = 0; i < whole; i += W) {
      long long b = block(in, st, out, ost, i);
      if (b >= 0 && bad < 0) bad = b;
    }
  if (whole < n) {  /* the last cases, padded with copies of the last one */
    double tin[${total_in} * W], tout[${total_out} * W];
    const double* tp[${n_in}];
    double* to[${n_out}];
    long long ts[${n_in}], tos[${n_out}], k, l, m = n - whole;
    for (k = 0; k < ${n_in}; k++) {
      double* d = tin + off_in[k] * W;
      ts[k] = st[k] ? size_in[k] : 0;
      tp[k] = d;
      for (l = 0; l < (st[k] ? W : 1); l++) {
        long long c = whole + (l < m ? l : m - 1);
        memcpy(d + l * size_in[k], in[k] + c * st[k], size_in[k] * sizeof(double));
      }
    }
    for (k = 0; k < ${n_out}; k++) {
      to[k] = tout + off_out[k] * W;
      tos[k] = size_out[k];
    }
    i = block(tp, ts, to, tos, 0);
    if (i >= 0 && i < m && bad < 0) bad = whole + i;
    for (k = 0; k < ${n_out}; k++)
      for (l = 0; l < m; l++)
        memcpy(out[k] + (whole + l) * ost[k], to[k] + l * size_out[k],
               size_out[k] * sizeof(double));
  }
  return bad;
}

/* n_in, n_out, then the size of every input and output port */
const long long ${name}_ports[${n_ports}] = {${n_in}, ${n_out}, ${size_in}, ${size_out}};
"""
)


def _lane_offset(k: int, stride: str) -> str:
    """The offset of lane ``k``'s case from the block's first, ``stride`` apart."""
    return "" if k == 0 else f"{stride} + " if k == 1 else f"{k} * {stride} + "


def _port_pointers(ports_in: set[int], ports_out: set[int]) -> list[str]:
    """The block's first case of every port it uses, and the port's stride, as
    locals: the body then addresses each number at a fixed offset from them.
    Inputs and outputs never overlap (the runtime writes into fresh arrays or
    scratch), hence ``restrict``."""
    lines = [
        f"const double* restrict q{p} = in[{p}] + i0 * st[{p}]; const long long s{p} = st[{p}];"
        for p in sorted(ports_in)
    ]
    lines += [
        f"double* restrict o{p} = out[{p}] + i0 * ost[{p}]; const long long t{p} = ost[{p}];"
        for p in sorted(ports_out)
    ]
    return lines


#: Blocks ahead of the one being evaluated whose inputs a vector kernel asks
#: the memory system for (software prefetch: a closed form reads a dozen
#: input streams at once, more than the hardware's stream detectors follow).
PREFETCH_BLOCKS = 8


def _prefetches(ports_in: set[int], sizes_in: list[int]) -> list[str]:
    """Prefetches of every input port's numbers PREFETCH_BLOCKS blocks ahead:
    a block of a port of size s spans 32 s bytes, one prefetch per 64-byte
    line (a prefetch beyond the array's end is a hint, never a fault)."""
    out = []
    for p in sorted(ports_in):
        lines = (32 * sizes_in[p] + 63) // 64
        for k in range(lines):
            out.append(f"__builtin_prefetch(q{p} + {PREFETCH_BLOCKS * 4} * s{p} + {8 * k}, 0, 0);")
    return out


#: Input port sizes whose W cases a vector kernel loads as whole vectors
#: when the port is packed (stride = size), transposed in registers.
_PACKED_LOADS = (1, 3)


def _packed_load_macro(size: int) -> str:
    """``LOAD<size>(q, s, x0, ...)``: component j of the W = 4 cases from q
    into xj.  Packed (s = size): ``size`` whole-vector loads, then each
    component gathered from them by two-source shuffles (lanes 0-1 from one
    pair of vectors, 2-3 from another, then joined); else one number at a time."""
    names = [f"x{j}" for j in range(size)]
    loads = [f"V r{k}_ = p_[{k}];" for k in range(size)]
    picks = []
    for j in range(size):
        src = [divmod(c * size + j, 4) for c in range(4)]  # (vector, lane) of lane c

        def pair(a, b, at):
            (va, la), (vb, lb) = a, b
            mask = [0, 0, 0, 0]
            mask[at], mask[at + 1] = la, 4 + lb
            return f"__builtin_shuffle(r{va}_, r{vb}_, (M){{{', '.join(map(str, mask))}}})"

        if src == [(src[0][0], lane) for lane in range(4)]:  # one vector, in order
            picks.append(f"({names[j]}) = r{src[0][0]}_;")
            continue
        lo, hi = pair(src[0], src[1], 0), pair(src[2], src[3], 2)
        picks.append(f"({names[j]}) = __builtin_shuffle({lo}, {hi}, (M){{0, 1, 6, 7}});")
    strided = [
        f"({names[j]}) = (V){{(q)[{j}], (q)[(s) + {j}], (q)[2 * (s) + {j}], (q)[3 * (s) + {j}]}};"
        for j in range(size)
    ]
    body = " \\\n    ".join([*loads, *picks])
    other = " \\\n    ".join(strided)
    return (
        f"#define LOAD{size}(q, s, {', '.join(names)}) do {{ if ((s) == {size}) {{ "
        f"const VU* p_ = (const VU*)(q); \\\n    {body} }} \\\n"
        f"  else {{ {other} }} }} while (0)\n"
    )


_PACKED_LOAD_MACROS = (
    "/* an input port's W cases: whole vectors when packed (stride = size), else per number */\n"
    + "".join(_packed_load_macro(k) for k in _PACKED_LOADS)
)

#: Output port sizes whose W cases a vector kernel stores as whole vectors
#: when the port is packed (stride = size).
_PACKED_STORES = (1, 3)

_PACKED_STORE_MACROS = (
    "/* an output port's W cases: whole vectors when packed (stride = size), else per number */\n"
    "typedef double VU __attribute__((vector_size(32), aligned(8)));\n"
    "#define STORE1(o, t, x) do { if ((t) == 1) *(VU*)(o) = (x); \\\n"
    "  else { (o)[0] = (x)[0]; (o)[t] = (x)[1]; (o)[2 * (t)] = (x)[2]; (o)[3 * (t)] = (x)[3]; }"
    " } while (0)\n"
    "#define STORE3(o, t, x, y, z) do { if ((t) == 3) { VU* p_ = (VU*)(o); \\\n"
    "    p_[0] = __builtin_shuffle(__builtin_shuffle(x, y, (M){0, 4, 0, 1}), z, (M){0, 1, 4, 3});"
    " \\\n"
    "    p_[1] = __builtin_shuffle(__builtin_shuffle(y, z, (M){1, 5, 1, 2}), x, (M){0, 1, 6, 3});"
    " \\\n"
    "    p_[2] = __builtin_shuffle(__builtin_shuffle(z, x, (M){2, 7, 2, 3}), y, (M){0, 1, 7, 3}); }"
    " \\\n"
    "  else { int l_; for (l_ = 0; l_ < 4; l_++) { \\\n"
    "    (o)[l_ * (t)] = (x)[l_]; (o)[l_ * (t) + 1] = (y)[l_]; (o)[l_ * (t) + 2] = (z)[l_]; }"
    " } } while (0)\n"
)


def _source(fn: ca.Function) -> str:
    cg = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
    cg.add(fn)
    return cg.dump()


#: The closed forms the runtime evaluates in large batches (``contact()`` and
#: ``latch()`` through :func:`docking.engine.evaluate.closed_form`; the impact's
#: collision matrix for its checks, and its frictionless and sticking paths).
LANE_FUNCTIONS = (
    "contact_prescribed",
    "contact_torque_free",
    "latch",
    "impact_collision",
    "contact_impact_frictionless",
    "contact_impact_sticking",
)


def _generated_function(cf) -> ca.Function:
    """The casadi Function of a derivation as its emitted module builds it (the
    module's own text executed: the same graph as ``docking.engine.loader``)."""
    from derive.emit.casadi_printer import emit_function_source

    namespace: dict = {}
    exec(compile(emit_function_source(cf), f"<generated {cf.name}>", "exec"), namespace)  # noqa: S102
    return namespace["build"]()


def emit_lanes(forms: dict) -> dict[str, str]:
    """``c/<name>.c`` of every lane kernel the runtime compiles: the closed
    forms of :data:`LANE_FUNCTIONS` (``<function>_lanes``; the impact's closed
    forms with the outputs of :data:`docking.phases.impact.LANE_EXTRAS` after
    their own) and the input checks of
    :func:`docking.model.validate.kernel_functions`."""
    from docking.model.validate import kernel_functions
    from docking.phases.impact import LANE_EXTRAS, lane_function

    files: dict[str, str] = {}
    for name in LANE_FUNCTIONS:
        if name in forms:
            fn = _generated_function(forms[name])
            if name in LANE_EXTRAS:  # outputs the runtime would otherwise compute in a second pass
                fn = lane_function(fn)
            files[f"c/{name}_lanes.c"] = lane_source(fn, f"{name}_lanes")
    for name, fn in kernel_functions().items():
        files[f"c/{name}.c"] = lane_source(fn, name)
    return files
