"""Which rope length to design an input shaper on when the rope is hoisted during the move.

Run from the repository root (about a minute)::

    python docs/shaping_study.py

It prints the tables of ``docs/input_shaping.md``:

1. fig2 with pd (all three axes shaped, friction as shipped): the largest swing
   ``sqrt(theta1^2 + theta2^2)`` from 8 s on (after every shaped move has ended), for
   designs on rope lengths from 0.5 m to 1.2 m, relative to the unshaped run, and the
   default (the final length, 1.0 m);
2. the same question without friction and slew coupling: an independent linear pendulum
   of varying length, ``theta'' + 2 (l'/l) theta' + (g/l) theta = -a(t)/l``, under fig2's
   trolley move (0.3 -> 0.8 m) while the rope goes 0.5 -> 1.0 m, both shaped;
3. ablations of fig2 (no slew, no friction, both): theta1 and theta2 from 8 s on [deg],
   unshaped and with each shaper;
4. the swing modes of the linearization at the target with friction, and the period at
   which the pd run rings after the move.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from jibsway.engine import simulate
from jibsway.model.friction import Friction
from jibsway.model.linearize import linearize
from jibsway.reproduce import scenario_dir
from jibsway.scenario import load

G = 9.8
LENGTHS = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2)
SHAPERS = ("zv", "zvd", "ei")
AFTER = 8.0


def crane_residual(*sets: str) -> tuple[float, float, float]:
    sc = load(scenario_dir() / "fig2.toml", ['controller.kind="pd"', *sets])
    result = simulate(sc.system, sc.options)
    assert result.ok
    mask = result.t >= AFTER
    th = np.degrees(result.x[mask, 3:5])
    return (
        float(np.abs(th[:, 0]).max()),
        float(np.abs(th[:, 1]).max()),
        float(np.hypot(*th.T).max()),
    )


def pendulum_residual(sets: list[str]) -> float:
    sc = load(scenario_dir() / "fig2.toml", sets)
    ref = sc.system.reference

    def rhs(t: float, y: np.ndarray) -> list[float]:
        r = ref.evaluate(t)[0]
        l, ld, a = r[2], r[5], r[7]
        return [y[1], -2 * ld / l * y[1] - G / l * y[0] - a / l]

    sol = solve_ivp(
        rhs, (0.0, ref.end_time + 1e-9), [0.0, 0.0], rtol=1e-10, atol=1e-12, max_step=0.01
    )
    th, thd = sol.y[:, -1]
    return math.hypot(th, thd / math.sqrt(G / 1.0))


def main() -> None:
    base = crane_residual()
    print(
        f"fig2 pd unshaped, from {AFTER:g} s: theta1 {base[0]:.3f}, theta2 {base[1]:.3f}, "
        f"swing {base[2]:.3f} deg\n"
    )
    print("| design rope length [m] | " + " | ".join(f"{k}" for k in SHAPERS) + " |")
    print("| --- |" + " --- |" * len(SHAPERS))
    for length in (*LENGTHS, None):
        cells = []
        for kind in SHAPERS:
            sets = [f'reference.shaper="{kind}"'] + (
                [f"reference.shaper_length={length}"] if length else []
            )
            th1, th2, swing = crane_residual(*sets)
            cells.append(f"{100 * swing / base[2]:.0f} % ({th1:.2f} / {th2:.2f})")
        label = "default (final length)" if length is None else f"{length:g}"
        print(f"| {label} | " + " | ".join(cells) + " |")
    print("\nlinear pendulum of varying length, residual relative to the unshaped move")
    plain = pendulum_residual([])
    print("| design rope length [m] | " + " | ".join(SHAPERS) + " |")
    print("| --- |" + " --- |" * len(SHAPERS))
    for length in LENGTHS:
        cells = []
        for kind in SHAPERS:
            r = pendulum_residual(
                [f'reference.shaper="{kind}"', f"reference.shaper_length={length}"]
            )
            cells.append(f"{100 * r / plain:.0f} %")
        print(f"| {length:g} | " + " | ".join(cells) + " |")
    print("\nablations: residual theta1 / theta2 [deg] from 8 s on")
    print("| fig2 with | unshaped | " + " | ".join(SHAPERS) + " |")
    print("| --- | --- |" + " --- |" * len(SHAPERS))
    ablations = {
        "as shipped": [],
        "no slew": ["reference.alpha.target=15.0"],
        "no friction": ["friction.enabled=false"],
        "no slew, no friction": ["reference.alpha.target=15.0", "friction.enabled=false"],
    }
    for name, extra in ablations.items():
        cells = [crane_residual(*extra)]
        cells += [crane_residual(*extra, f'reference.shaper="{kind}"') for kind in SHAPERS]
        print(f"| {name} | " + " | ".join(f"{a:.2f} / {b:.2f}" for a, b, _ in cells) + " |")
    lin = linearize(np.array([math.radians(45), 0.8, 1.0, 0, 0]), friction=Friction())
    ev = np.linalg.eigvals(lin.A)
    modes = sorted({round(abs(e.imag), 4) for e in ev if abs(e.imag) > 1e-6})
    print(
        f"\nswing modes of the linearization at the target, with friction: {modes} rad/s; "
        f"sqrt(g / l) = {math.sqrt(G):.4f}"
    )
    sc = load(scenario_dir() / "fig2.toml", ['controller.kind="pd"'])
    result = simulate(sc.system, sc.options)
    mask = result.t > 6.0
    swing = result.x[mask, 4] - result.x[mask, 4].mean()
    crossings = result.t[mask][np.flatnonzero(np.diff(np.sign(swing)) != 0)]
    print(
        f"pd on fig2 rings at a period of {2 * np.mean(np.diff(crossings)):.3f} s after 6 s; "
        f"2 pi sqrt(l / g) = {2 * math.pi / math.sqrt(G):.3f} s"
    )


if __name__ == "__main__":
    main()
