"""The plant of a scenario as an FMI 2.0 co-simulation FMU (``jibsway export-fmu``).

The FMU has inputs ``T, Fx, Fl`` [N m, N, N], outputs the ten states of ``trajectory.csv``
(``alpha, x, l, theta1, theta2`` and their rates, SI and rad) and its derived columns
``payload_x``, ``payload_y``, ``payload_z`` [m] and ``rope_tension`` [N]
(:func:`~jibsway.interop.plant.plant_outputs`), and parameters: the
scenario's plant ``m, Mt, J0, g`` (tunable: a change applies from the next communication
step), the internal step ``dt`` and the initial state ``initial.alpha`` ...
``initial.theta2_dot`` (fixed, SI and rad, unlike the scenario file's degrees), each with
the scenario's value as its start.  Every variable has a unit and a declared type
(``<UnitDefinitions>`` and ``<TypeDefinitions>`` in ``modelDescription.xml``; angles
display in deg), and every start value is written as the shortest decimal that reads back
as the same float.  Inside, classic RK4 at ``dt`` advances each communication step with
the inputs held, exactly as ``jibsway simulate`` integrates a replay of the same commands.

The step rule: a communication step must be a whole multiple of ``dt`` (at most 100 000 of
them) and start on the ``dt`` grid.  Consecutive steps may differ in size (so the FMU
declares ``canHandleVariableCommunicationStepSize = true``, which lets an importer shorten
the last step to its stop time), but FMI 2.0 has no attribute for "multiples of a fixed
step", so the rule is stated here and enforced at each ``doStep``.

A call the plant cannot honour is refused before anything is integrated: a communication
time or step that is not finite, off the grid or too long, an input that is not finite, or
a parameter out of its range (``dt``, ``m``, ``Mt``, ``J0`` finite and > 0, ``g`` finite,
the initial state finite with ``initial.l > 0`` and ``|initial.theta2|`` below the model's
limit; these are checked when initialization ends and at each step).  The reason is logged
at the error status and the call fails with fmi2Fatal, the only failing status pythonfmu 0.7
lets Python return (it has no path to fmi2Error); the instance is then ended, and fmpy's
``simulate_fmu`` raises.  When the plant leaves its domain (``l <= 0``,
``|theta2| >= 89 deg``, a state not finite or M singular, as ``simulate`` stops), the step
returns fmi2Discard with the instance marked terminated: the importer ends the run at the
last valid communication point, the reason in the log, and every later step is refused so.

What the FMU carries, and what it cannot:

* carried: the plant's parameters and initial state, friction (9) with the Stribeck
  terms, every disturbance part, the wind (force and turbulent; the turbulent record
  repeats after the scenario's duration), the drive saturation, and the model's domain
  (it stops with an error when ``l <= 0``, ``|theta2| >= 89 deg``, a state is not finite or
  M is singular, as ``simulate`` does);
* ignored, because the FMU is the plant: the controller, the reference, ``mode``,
  ``control_dt`` and ``duration`` (the importer chooses the stop time);
* refused (exit 2), because the FMU's outputs are the true states and it has no
  controller side: sensor noise, quantization and delay, and drive rate limits;
* carried: the end buffers (``rope_length`` or ``trolley_range`` set to ``buffer``), as
  forces of the plant;
* dropped with a warning: the other ``[limits]``/``[events]`` settings (the importer
  sees the states and can watch them itself), and ``method = "dop853"`` (the FMU steps
  with RK4 at ``dt``).

Self-contained: the FMU's script is generated at export time from the package's own
source (:mod:`jibsway.interop.codegen`: the equations generated from the Lagrangian,
the friction, disturbance and wind kernels, and :func:`~jibsway.interop.plant.plant_derivative`)
and runs on Python and numpy alone, without jibsway or numba.  Building needs pythonfmu
(the ``fmu`` extra).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from .. import __version__
from ..engine.checks import step_status
from ..engine.events import Limits
from ..engine.tableau import STAGES, combine, stage_state, stage_time
from ..errors import InputError, install_hint
from ..model.devices import STATE_NAMES
from ..scenario import Scenario
from ..scenario.toml_out import dumps
from .codegen import closure_source
from .plant import (
    ARRAY_NAMES,
    OUTPUT_NAMES,
    PlantArrays,
    plant_derivative,
    plant_outputs,
    refuse_drives,
    workspace,
)

MODEL_NAME = "JibswayCrane"
SLAVE_MARKER = "# --- FMU script ---"
STATES = STATE_NAMES
"""The FMU's outputs that are states, in the state order."""
OUTPUTS = OUTPUT_NAMES
"""The FMU's outputs after the states: the trajectory's derived columns."""
ARRAYS = ARRAY_NAMES[1:-1]
"""The plant's arrays in :func:`~jibsway.interop.plant.plant_derivative`'s order after
``plant_params`` (the FMU reads ``plant_params`` into its parameters and ``init_x`` into its
outputs' start)."""


def check_representable(scenario: Scenario) -> list[str]:
    """Refuse what the FMU cannot represent (:class:`InputError`); warnings for what it drops."""
    system = scenario.system
    source = scenario.source
    sensor = system.sensor
    why = "the FMU is the plant and outputs the true states"
    for key, levels, what in (
        ("noise", sensor.noise_std, "sensor noise"),
        ("quantization", sensor.quantization, "quantization"),
    ):
        if any(v > 0 for v in levels):
            i = next(i for i, v in enumerate(levels) if v > 0)
            raise InputError(
                f"sensor.{key}.{STATE_NAMES[i]}",
                f"{what} is not part of the plant ({why}); set it to 0 to export",
                source,
            )
    if sensor.delay_steps:
        raise InputError(
            "sensor.delay",
            f"a measurement delay is not part of the plant ({why}); set it to 0",
            source,
        )
    refuse_drives(system, source, "the FMU")
    try:  # the end buffers' RK4 bound at the FMU's default step (make_model checks it alike)
        system.limits.table(system.plant, scenario.options.dt)
    except InputError as err:
        raise err.with_source(source) from None
    for axis, rate in zip(("T", "Fx", "Fl"), system.actuator.max_rate, strict=True):
        if math.isfinite(rate):
            raise InputError(
                f"actuator.{axis}_rate",
                "a rate limit is a state of the drive that depends on how the importer "
                "samples its commands; the FMU carries saturation only (remove the rate limit)",
                source,
            )
    warnings = []
    if system.limits != Limits():
        warnings.append(
            f"{source}: [limits]/[events] are not in the FMU but its end buffers (events "
            "set to buffer): it stops only outside the model's domain (l <= 0, "
            "|theta2| >= 89 deg, non-finite states)"
        )
    from ..engine.plan import fixed_step

    if not fixed_step(scenario.options):
        warnings.append(
            f"{source}: method = {scenario.options.method!r} is not in the FMU: it steps "
            f"with RK4 at dt = {scenario.options.dt:g} s"
        )
    return warnings


def fmu_script() -> str:
    """The FMU's Python script: the generated plant, then the slave class."""
    slave = (Path(__file__).with_name("_fmu_slave.py")).read_text(encoding="utf-8")
    _, sep, tail = slave.partition("\n" + SLAVE_MARKER + "\n")
    if not sep:
        raise RuntimeError(f"_fmu_slave.py lacks the line {SLAVE_MARKER!r}")
    header = (
        f'"""jibsway {__version__}: the tower crane plant as an FMI 2.0 co-simulation '
        "slave.\n\nGenerated by `jibsway export-fmu` from the package's source; do not "
        'edit.\nNeeds Python 3.10+ and numpy.\n"""\n\n'
    )
    # everything the slave calls, from the package's one source of each
    plant = closure_source(
        [
            PlantArrays,
            plant_derivative,
            plant_outputs,
            workspace,
            stage_time,
            stage_state,
            combine,
            step_status,
        ]
    )
    constants = (
        f"STATES = {STATES!r}\nOUTPUTS = {OUTPUTS!r}\nARRAYS = {ARRAYS!r}\nSTAGES = {STAGES!r}\n"
    )
    return header + plant + "\n" + constants + "\n\n" + tail.lstrip("\n")


def plant_files(scenario: Scenario) -> dict[str, bytes]:
    """The FMU's resources besides the script: ``plant.npz`` and ``plant.json``."""
    import io

    arrays = PlantArrays.from_system(scenario.system, scenario.options.duration, saturation=True)
    buf = io.BytesIO()
    np.savez(buf, **{name: getattr(arrays, name) for name in ARRAY_NAMES})
    info = {
        "jibsway_version": __version__,
        "source": scenario.source,
        "dt": scenario.options.dt,
        "duration": scenario.options.duration,
        "theta2_limit": scenario.options.theta2_limit,
        "arrays": list(ARRAY_NAMES),
    }
    return {
        "plant.npz": buf.getvalue(),
        "plant.json": (json.dumps(info, indent=2) + "\n").encode(),
    }


def export_fmu(scenario: Scenario, out: str | Path) -> list[str]:
    """Write the scenario's plant as an FMU to ``out`` (a ``.fmu`` file); return warnings.

    The FMU is built in a temporary folder and moved into place, so ``out`` is either the
    complete new FMU or untouched.

    Raises
    ------
    InputError
        When the scenario holds something the FMU cannot represent, ``out`` is not a
        ``.fmu`` path, or pythonfmu is not installed.
    """
    out = Path(out)
    if out.suffix != ".fmu":
        raise InputError("--out", f"must be a file name ending in .fmu, got {out}", "command line")
    if out.is_dir():
        raise InputError("--out", f"{out} is a folder; give a .fmu file name", "command line")
    warnings = check_representable(scenario)
    try:
        from pythonfmu import FmuBuilder
    except ImportError:
        raise InputError(
            "export-fmu", "needs pythonfmu: " + install_hint("fmu"), "command line"
        ) from None
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".jibsway-fmu-", dir=out.parent) as tmp:
        work = Path(tmp)
        src = work / "src"
        docs = work / "documentation"
        src.mkdir()
        docs.mkdir()
        script = src / f"{MODEL_NAME}.py"
        script.write_text(fmu_script(), encoding="utf-8")
        project = []
        for name, data in plant_files(scenario).items():
            (src / name).write_bytes(data)
            project.append(src / name)
        header = f"Resolved by jibsway {__version__} from {scenario.source} (export-fmu)"
        (docs / "scenario.resolved.toml").write_text(dumps(scenario.resolved, header=header))
        (docs / "index.html").write_text(_documentation(scenario), encoding="utf-8")
        built = work / "out.fmu"
        # pythonfmu imports the script by its name and leaves its folder on sys.path:
        # keep neither, so a second export in this process builds from its own script
        path, module = list(sys.path), sys.modules.pop(MODEL_NAME, None)
        try:
            FmuBuilder.build_FMU(
                script,
                dest=built,
                project_files=project,
                documentation_folder=docs,
                # steps may differ in size, each a whole multiple of dt (see the module doc)
                canHandleVariableCommunicationStepSize=True,
            )
        finally:
            sys.path[:] = path
            sys.modules.pop(MODEL_NAME, None)
            if module is not None:
                sys.modules[MODEL_NAME] = module
        os.replace(built, out)
        shutil.rmtree(src, ignore_errors=True)
    return warnings


def _documentation(scenario: Scenario) -> str:
    import html

    text = html.escape(__doc__ or "")
    return (
        "<!doctype html><meta charset='utf-8'><title>jibsway FMU</title>"
        f"<h1>jibsway {__version__}: {html.escape(scenario.source)}</h1>"
        f"<pre>{text}</pre><p>The resolved scenario: scenario.resolved.toml</p>\n"
    )
