"""Symbolic derivation of the tower crane model and generation of its numeric kernels.

The equations of motion (8) are derived once from the Lagrangian of the kinematics in
the paper's Fig. 1 and written to ``_generated.py`` as plain-``math`` Python that numba
compiles, and its ``mass_and_bias`` once more to ``_terms.py`` as a function of scalars
(:func:`terms_source`: the same expressions in the same order, rewritten mechanically).
The hook-and-payload model (a hook on the rope, the payload on a sling below it,
:func:`derive_rigging`) goes to ``_generated_rigging.py`` the same way.  This module is the
one generator of all three: ``python -m jibsway.model.derive`` rewrites them (``--check``
compares); tests check that the files in the repository are exactly what it produces.

The kinematics (jib slewed by ``alpha`` about the vertical)::

    trolley  = Rz(alpha) [x, 0, 0]
    payload  = Rz(alpha) [x + l S1 C2,  l S2,  -l C1 C2]
    V        = -m g l C1 C2

with ``S1 = sin(theta1)``, ``C2 = cos(theta2)`` and so on.  ``M`` is the Hessian of the
kinetic energy in the velocities, ``C`` follows from the Christoffel symbols of ``M`` (so
``Mdot - 2C`` is skew-symmetric by construction) and ``G`` is the gradient of ``V``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

GENERATED_PATH = Path(__file__).with_name("_generated.py")
TERMS_PATH = Path(__file__).with_name("_terms.py")

COORDINATES = ("alpha", "x", "l", "theta1", "theta2")
PARAMETERS = ("m", "Mt", "J0", "g")

RIGGING_PATH = Path(__file__).with_name("_generated_rigging.py")
RIGGING_COORDINATES = ("alpha", "x", "l", "theta1", "theta2", "phi1", "phi2")
RIGGING_PARAMETERS = ("m", "Mt", "J0", "g", "m_hook", "s")


def _reduce_trig(expr: Any, angles: tuple[Any, ...]) -> Any:
    """Canonical form of a polynomial in sin/cos of ``angles``: cos^2 = 1 - sin^2 applied fully.

    Division by the ideal {c_i^2 + s_i^2 - 1} leaves a remainder of degree <= 1 in each
    cosine, so identical functions get identical expressions and CSE sees through them.
    """
    import sympy as sp

    s = sp.symbols(f"s0:{len(angles)}")
    c = sp.symbols(f"c0:{len(angles)}")
    to_poly = {}
    for a, si, ci in zip(angles, s, c, strict=True):
        to_poly[sp.sin(a)] = si
        to_poly[sp.cos(a)] = ci
    back = {v: k for k, v in to_poly.items()}
    e = sp.expand(sp.expand(expr).xreplace(to_poly))
    if e == 0:
        return sp.Integer(0)
    ideal = [ci**2 + si**2 - 1 for si, ci in zip(s, c, strict=True)]
    _, rem = sp.reduced(e, ideal, *c, *s, order="lex")
    return sp.expand(rem.xreplace(back))


def _kinematics(coordinates: tuple[str, ...]) -> tuple[Any, Any, Any, Any]:
    """Symbols ``q`` and ``qd`` of ``coordinates`` (``alpha`` first), the jib-frame velocity
    of a point given in the jib frame as a function of ``q``, and ``Rz(alpha)``."""
    import sympy as sp

    q = sp.symbols(" ".join(coordinates), real=True)
    qd = sp.symbols(" ".join(f"{name}_dot" for name in coordinates), real=True)
    t = sp.Symbol("t")

    # Differentiate positions along a path q(t), then replace q(t) by symbols.
    qt = [sp.Function(f"{name}_t")(t) for name in coordinates]
    sub_path = dict(zip(q, qt, strict=True))
    sub_back = {}
    for qi_t, qi, qdi in zip(qt, q, qd, strict=True):
        sub_back[sp.Derivative(qi_t, t)] = qdi
        sub_back[qi_t] = qi

    # Velocities in the jib frame: v = d/dt p_local + omega x p_local, omega = [0, 0, alpha_dot];
    # the rotation Rz(alpha) preserves |v|, so alpha drops out of the energy as it should.
    omega = sp.Matrix([0, 0, qd[0]])

    def velocity(p: Any) -> Any:
        return p.subs(sub_path).diff(t).subs(sub_back) + omega.cross(p)

    alpha = q[0]
    rz = sp.Matrix(
        [
            [sp.cos(alpha), -sp.sin(alpha), 0],
            [sp.sin(alpha), sp.cos(alpha), 0],
            [0, 0, 1],
        ]
    )
    return q, qd, velocity, rz


def _hanging(length: Any, a1: Any, a2: Any) -> Any:
    """``length`` along the direction ``(a1, a2)`` in the rope angles' convention (3, 1):
    ``length [sin(a1) cos(a2), sin(a2), -cos(a1) cos(a2)]``."""
    import sympy as sp

    return sp.Matrix(
        [
            length * sp.sin(a1) * sp.cos(a2),
            length * sp.sin(a2),
            -length * sp.cos(a1) * sp.cos(a2),
        ]
    )


def derive() -> dict[str, Any]:
    """Derive M, C, G, the bias vector and the energies symbolically.

    Returns
    -------
    dict
        Keys ``q``, ``qd``, ``params`` (sympy symbols) and ``M``, ``C``, ``G``, ``h``
        (``C qd + G``), ``T`` (kinetic energy), ``V`` (potential energy), ``payload``
        (world position of the payload).
    """
    import sympy as sp

    q, qd, velocity, rz = _kinematics(COORDINATES)
    m, Mt, J0, g = sp.symbols("m Mt J0 g", positive=True)
    x, l, th1, th2 = q[1:]

    trolley = sp.Matrix([x, 0, 0])
    payload = trolley + _hanging(l, th1, th2)
    v_trolley = velocity(trolley)
    v_payload = velocity(payload)
    kinetic = (
        sp.Rational(1, 2) * J0 * qd[0] ** 2
        + sp.Rational(1, 2) * Mt * (v_trolley.T * v_trolley)[0]
        + sp.Rational(1, 2) * m * (v_payload.T * v_payload)[0]
    )
    potential = -m * g * l * sp.cos(th1) * sp.cos(th2)

    def reduce(e: Any) -> Any:
        return _reduce_trig(e, (th1, th2))

    n = len(q)
    M = sp.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            entry = reduce(sp.diff(kinetic, qd[i], qd[j]))
            M[i, j] = entry
            M[j, i] = entry

    # Christoffel symbols of the first kind: C_kj = sum_i c_ijk qd_i.
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = reduce(
                sum(
                    sp.Rational(1, 2)
                    * (sp.diff(M[k, j], q[i]) + sp.diff(M[k, i], q[j]) - sp.diff(M[i, j], q[k]))
                    * qd[i]
                    for i in range(n)
                )
            )
    G = sp.Matrix([reduce(sp.diff(potential, qi)) for qi in q])
    h = (C * sp.Matrix(qd) + G).applyfunc(reduce)
    kinetic_quadratic = reduce(sp.Rational(1, 2) * (sp.Matrix(qd).T * M * sp.Matrix(qd))[0])
    return {
        "q": q,
        "qd": qd,
        "params": (m, Mt, J0, g),
        "M": M,
        "C": C,
        "G": G,
        "h": h,
        "T": kinetic_quadratic,
        "V": potential,
        "payload": (rz * payload).applyfunc(sp.expand),
    }


Outputs = list[tuple[str, Any]]
"""``(target, expression)`` pairs of a generated function: ``out[i, j] = ...``."""
Function = tuple[str, str, list[str], Outputs, str | None]
"""A generated function: ``(name, doc, arguments, outputs, returned expression or None)``."""


def _matrix(target: str, A: Any, rows: int, cols: int) -> Outputs:
    """``target[i, j]`` for every entry of the ``(rows, cols)`` matrix ``A``, row-major."""
    return [(f"{target}[{i}, {j}]", A[i, j]) for i in range(rows) for j in range(cols)]


def _vector(target: str, v: Any, n: int) -> Outputs:
    """``target[i]`` for the ``n`` entries of ``v``."""
    return [(f"{target}[{i}]", v[i]) for i in range(n)]


def _emit_function(fn: Function, unpack: list[str]) -> str:
    """The source of the generated function ``fn``: the lines ``unpack`` (its arguments'
    entries it uses), then the common subexpressions of its outputs and the outputs."""
    import sympy as sp
    from sympy.printing.pycode import PythonCodePrinter

    name, doc, args, outputs, returns = fn
    printer = PythonCodePrinter({"fully_qualified_modules": True, "standard": "python3"})
    exprs = [expr for _, expr in outputs]
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"), optimizations="basic")
    lines = [f"def {name}({', '.join(args)}):", f'    """{doc}"""']
    lines += [f"    {u}" for u in unpack]
    for sym, expr in replacements:
        lines.append(f"    {sym} = {printer.doprint(expr)}")
    for (target, _), expr in zip(outputs, reduced, strict=True):
        lines.append(f"    {target} = {printer.doprint(expr)}")
    if returns is not None:
        lines.append(f"    return {returns}")
    return "\n".join(lines) + "\n"


def _emit_module(
    docstring: str,
    coordinates: tuple[str, ...],
    parameters: tuple[str, ...],
    table: list[Function],
) -> str:
    """The source of a generated module: its ``docstring``, then one function per row of
    ``table``, each unpacking from its arguments ``q``, ``qd`` and ``p`` (named by
    ``coordinates`` and ``parameters``) the entries its expressions use, in that order."""
    import sympy as sp

    unpack = {
        "q": [f"{name} = q[{i}]" for i, name in enumerate(coordinates)],
        "qd": [f"{name}_dot = qd[{i}]" for i, name in enumerate(coordinates)],
        "p": [f"{name} = p[{i}]" for i, name in enumerate(parameters)],
    }
    funcs = []
    for fn in table:
        args, outputs = fn[2], fn[3]
        names = {str(sym) for _, e in outputs for sym in sp.sympify(e).free_symbols}
        lines = [ln for arg in ("q", "qd", "p") if arg in args for ln in unpack[arg]]
        funcs.append(_emit_function(fn, [ln for ln in lines if ln.split(" = ")[0] in names]))
    header = f'"""{docstring}\n"""\n\n# fmt: off\n# ruff: noqa\nimport math\n\n\n'
    return header + "\n\n".join(funcs)


def generate() -> str:
    """Return the source text of ``_generated.py``."""
    import sympy as sp

    d = derive()
    n = len(COORDINATES)
    M, C, G, h = d["M"], d["C"], d["G"], d["h"]
    jac = d["payload"].jacobian(sp.Matrix(d["q"]))
    table: list[Function] = [
        (
            "mass_matrix",
            "(8) inertia matrix M(q), written into out (5, 5).",
            ["q", "p", "out"],
            _matrix("out", M, n, n),
            None,
        ),
        (
            "coriolis_matrix",
            "(8) Coriolis/centripetal matrix C(q, qd) from Christoffel symbols, into out (5, 5).",
            ["q", "qd", "p", "out"],
            _matrix("out", C, n, n),
            None,
        ),
        (
            "gravity",
            "(8) gravity vector G(q), into out (5,).",
            ["q", "p", "out"],
            _vector("out", G, n),
            None,
        ),
        (
            "bias",
            "C(q, qd) qd + G(q), into out (5,).",
            ["q", "qd", "p", "out"],
            _vector("out", h, n),
            None,
        ),
        (
            "mass_and_bias",
            "M(q) into M (5, 5) and C(q, qd) qd + G(q) into h (5,), sharing subexpressions.",
            ["q", "qd", "p", "M", "h"],
            _matrix("M", M, n, n) + _vector("h", h, n),
            None,
        ),
        (
            "energy",
            "Total mechanical energy T + V.",
            ["q", "qd", "p"],
            [("kinetic", d["T"]), ("potential", d["V"])],
            "kinetic + potential",
        ),
        (
            "payload_position",
            "World position of the payload relative to the slew axis at jib height, into out (3,).",
            ["q", "out"],
            _vector("out", d["payload"], 3),
            None,
        ),
        (
            "payload_jacobian",
            "d(payload position)/dq (3, 5): maps a force on the payload to generalized forces.",
            ["q", "out"],
            _matrix("out", jac, 3, n),
            None,
        ),
    ]
    docstring = (
        "Generated by jibsway.model.derive from the Lagrangian. Do not edit.\n\n"
        "Parameter vector p = [m, Mt, J0, g]; q = [alpha, x, l, theta1, theta2]."
    )
    return _emit_module(docstring, COORDINATES, PARAMETERS, table)


def derive_rigging() -> dict[str, Any]:
    """Derive M, the bias vector and the energies of the hook-and-payload model.

    The hook (mass ``m_hook``) hangs on the hoist rope as the rigid model's payload does;
    the payload (mass ``m``) hangs below it on a sling of length ``s`` whose direction
    ``(phi1, phi2)`` is absolute, in the jib frame, in the rope angles' convention::

        hook     = Rz(alpha) [x + l S1 C2,  l S2,  -l C1 C2]
        payload  = hook + Rz(alpha) [s sin(phi1) cos(phi2),  s sin(phi2),  -s cos(phi1) cos(phi2)]
        V        = -g (m_hook + m) l C1 C2 - g m s cos(phi1) cos(phi2)

    Returns
    -------
    dict
        Keys ``q``, ``qd`` (7), ``params`` (6) (sympy symbols) and ``M`` (7, 7), ``h``
        (``C qd + G``, 7), ``T``, ``V``, ``hook`` and ``payload`` (world positions, 3).
    """
    import sympy as sp

    q, qd, velocity, rz = _kinematics(RIGGING_COORDINATES)
    m, Mt, J0, g, m_hook, s = sp.symbols(" ".join(RIGGING_PARAMETERS), positive=True)
    x, l, th1, th2, ph1, ph2 = q[1:]

    trolley = sp.Matrix([x, 0, 0])
    hook = trolley + _hanging(l, th1, th2)
    payload = hook + _hanging(s, ph1, ph2)
    v_trolley = velocity(trolley)
    v_hook = velocity(hook)
    v_payload = velocity(payload)
    kinetic = (
        sp.Rational(1, 2) * J0 * qd[0] ** 2
        + sp.Rational(1, 2) * Mt * (v_trolley.T * v_trolley)[0]
        + sp.Rational(1, 2) * m_hook * (v_hook.T * v_hook)[0]
        + sp.Rational(1, 2) * m * (v_payload.T * v_payload)[0]
    )
    potential = g * (m_hook * hook[2] + m * payload[2])

    def reduce(e: Any) -> Any:
        return _reduce_trig(e, (th1, th2, ph1, ph2))

    n = len(q)
    M = sp.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            entry = reduce(sp.diff(kinetic, qd[i], qd[j]))
            M[i, j] = entry
            M[j, i] = entry
    # C qd from the Christoffel symbols: (C qd)_k = sum_ij (dM_kj/dq_i - dM_ij/dq_k / 2) qd_i qd_j
    qdv = sp.Matrix(qd)
    Mdot = sum((sp.diff(M, q[i]) * qd[i] for i in range(n)), sp.zeros(n, n))
    quad = (qdv.T * M * qdv)[0]
    G = [sp.diff(potential, qi) for qi in q]
    h = sp.Matrix(
        [reduce((Mdot * qdv)[k] - sp.Rational(1, 2) * sp.diff(quad, q[k]) + G[k]) for k in range(n)]
    )
    kinetic_quadratic = reduce(sp.Rational(1, 2) * quad)
    return {
        "q": q,
        "qd": qd,
        "params": (m, Mt, J0, g, m_hook, s),
        "M": M,
        "h": h,
        "T": kinetic_quadratic,
        "V": reduce(potential),
        "hook": (rz * hook).applyfunc(sp.expand),
        "payload": (rz * payload).applyfunc(sp.expand),
    }


def generate_rigging() -> str:
    """Return the source text of ``_generated_rigging.py``."""
    import sympy as sp

    d = derive_rigging()
    n = len(RIGGING_COORDINATES)
    M, h = d["M"], d["h"]
    jac = d["payload"].jacobian(sp.Matrix(d["q"]))
    table: list[Function] = [
        (
            "mass_matrix",
            "Inertia matrix M(q), written into out (7, 7).",
            ["q", "p", "out"],
            _matrix("out", M, n, n),
            None,
        ),
        (
            "bias",
            "C(q, qd) qd + G(q), into out (7,).",
            ["q", "qd", "p", "out"],
            _vector("out", h, n),
            None,
        ),
        (
            "mass_and_bias",
            "M(q) into M (7, 7) and C(q, qd) qd + G(q) into h (7,), sharing subexpressions.",
            ["q", "qd", "p", "M", "h"],
            _matrix("M", M, n, n) + _vector("h", h, n),
            None,
        ),
        (
            "energy",
            "Total mechanical energy T + V [J].",
            ["q", "qd", "p"],
            [("kinetic", d["T"]), ("potential", d["V"])],
            "kinetic + potential",
        ),
        (
            "hook_position",
            "World position of the hook relative to the slew axis at jib height, into out (3,).",
            ["q", "out"],
            _vector("out", d["hook"], 3),
            None,
        ),
        (
            "payload_position",
            "World position of the payload relative to the slew axis at jib height, into out (3,).",
            ["q", "p", "out"],
            _vector("out", d["payload"], 3),
            None,
        ),
        (
            "payload_jacobian",
            "d(payload position)/dq (3, 7): maps a force on the payload to generalized forces.",
            ["q", "p", "out"],
            _matrix("out", jac, 3, n),
            None,
        ),
    ]
    docstring = (
        "Generated by jibsway.model.derive from the hook-and-payload Lagrangian. Do not edit.\n\n"
        "Parameter vector p = [m, Mt, J0, g, m_hook, s];\n"
        "q = [alpha, x, l, theta1, theta2, phi1, phi2]."
    )
    return _emit_module(docstring, RIGGING_COORDINATES, RIGGING_PARAMETERS, table)


TERMS_ARGS = "x, l, s1, c1, s2, c2, alpha_dot, x_dot, l_dot, theta1_dot, theta2_dot, m, Mt, J0, g"
TERMS_OUTS = ("M00", "M01", "M02", "M03", "M04", "M11", "M12", "M13", "M14", "M22", "M33", "M44")


def terms_source(generated: str) -> str:
    """The text of ``_terms.py`` from the text of ``_generated.py``.

    ``mass_and_bias`` on scalars, returning scalars, with the sines and cosines of the swing
    angles passed in: a lane of the lane engine cannot index arrays of its own and computes
    them once per stage (:mod:`jibsway.model.vmath`), and the scalar engine shares one set
    of them between the plant and the controller (:func:`jibsway.model.kernels.shared_sincos`).
    The generated expressions are kept as they are, in their order, so with the same sines
    and cosines the numbers are the same to the bit.  Only the upper triangle's non-zero
    entries of M (:data:`TERMS_OUTS`) and h are returned.
    """
    import re

    lines = generated.splitlines()
    start = lines.index("def mass_and_bias(q, qd, p, M, h):")
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("def ")), None)
    body = []
    kept: dict[str, str] = {}
    for line in lines[start + 2 : end]:  # past the def line and the docstring
        s = line.strip()
        if not s or re.fullmatch(r"\w+ = q(d)?\[\d\]", s) or re.fullmatch(r"\w+ = p\[\d\]", s):
            continue
        s = s.replace("math.sin(theta1)", "s1").replace("math.cos(theta1)", "c1")
        s = s.replace("math.sin(theta2)", "s2").replace("math.cos(theta2)", "c2")
        if "math." in s or re.search(r"\btheta[12]\b", s):
            raise ValueError(f"cannot rewrite {s!r}")
        m = re.fullmatch(r"M\[(\d), (\d)\] = (.*)", s)
        if m:
            name = f"M{m.group(1)}{m.group(2)}"
            if name in TERMS_OUTS:
                kept[name] = m.group(3)
            continue
        m = re.fullmatch(r"h\[(\d)\] = (.*)", s)
        if m:
            kept[f"h{m.group(1)}"] = m.group(2)
            continue
        body.append("    " + s)
    outs = (*TERMS_OUTS, *(f"h{i}" for i in range(5)))
    text = [
        '"""Generated by jibsway.model.derive from model/_generated.py. Do not edit."""',
        "",
        "# fmt: off",
        "# ruff: noqa",
        "from .._jit import kernel",
        "",
        "",
        "@kernel(force_inline=True)",
        f"def mass_and_bias({TERMS_ARGS}):",
        '    """model/_generated.py mass_and_bias on scalars: (M upper entries, h (5))."""',
        *body,
        *(f"    {name} = {kept[name]}" for name in outs),
        f"    return ({', '.join(outs)})",
        "",
    ]
    return "\n".join(text)


def main(argv: list[str] | None = None) -> int:
    """Write ``_generated.py``, ``_terms.py`` and ``_generated_rigging.py`` (or compare them
    with ``--check``)."""
    argv = sys.argv[1:] if argv is None else argv
    text = generate()
    files = (
        (GENERATED_PATH, text),
        (TERMS_PATH, terms_source(text)),
        (RIGGING_PATH, generate_rigging()),
    )
    if "--check" in argv:
        stale = [path for path, want in files if path.read_text() != want]
        for path in stale:
            print(f"{path} is out of date")
        if not stale:
            print("up to date")
        return 1 if stale else 0
    for path, want in files:
        path.write_text(want)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
