"""Writes :mod:`jibsway.model._terms` from the generated model.

The lane engine needs :func:`jibsway.model._generated.mass_and_bias` as a function of
scalars that returns scalars (a lane cannot index arrays of its own), with the sines and
cosines of the swing angles passed in, since it computes them once per stage with
:mod:`jibsway.model.vmath`; the scalar engine uses it to share one set of sines and
cosines between the plant and the controller
(:func:`jibsway.model.kernels.shared_sincos`).  This rewrites the generated source
mechanically: the same expressions in the same order, so with the same sines and cosines
the numbers are the same to the bit.  ``python -m jibsway.model._terms_codegen``
rewrites the file; a test checks it is up to date.
"""

from __future__ import annotations

import inspect
import re
from pathlib import Path

from . import _generated

TARGET = Path(__file__).with_name("_terms.py")
ARGS = "x, l, s1, c1, s2, c2, alpha_dot, x_dot, l_dot, theta1_dot, theta2_dot, m, Mt, J0, g"
OUTS = ("M00", "M01", "M02", "M03", "M04", "M11", "M12", "M13", "M14", "M22", "M33", "M44")


def source() -> str:
    """The text of ``_terms.py``."""
    src = inspect.getsource(_generated.mass_and_bias)
    body = []
    kept: dict[str, str] = {}
    for line in src.splitlines()[2:]:  # drop the def line and the docstring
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
            if name in OUTS:
                kept[name] = m.group(3)
            continue
        m = re.fullmatch(r"h\[(\d)\] = (.*)", s)
        if m:
            kept[f"h{m.group(1)}"] = m.group(2)
            continue
        body.append("    " + s)
    outs = (*OUTS, *(f"h{i}" for i in range(5)))
    lines = [
        '"""Written by jibsway.model._terms_codegen from model/_generated.py. Do not edit."""',
        "",
        "# fmt: off",
        "# ruff: noqa",
        "from .._jit import kernel",
        "",
        "",
        "@kernel(force_inline=True)",
        f"def mass_and_bias({ARGS}):",
        '    """model/_generated.py mass_and_bias on scalars: (M upper entries, h (5))."""',
        *body,
        *(f"    {name} = {kept[name]}" for name in outs),
        f"    return ({', '.join(outs)})",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    TARGET.write_text(source())
