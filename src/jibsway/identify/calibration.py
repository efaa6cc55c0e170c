"""The plant friction calibrated to the paper's baselines, for ``jibsway reproduce``.

The paper gives no friction coefficients, but it prints the gains of SMC, LQR and ASRC in
full, so their reaching times and the swing ratios between them depend on the plant alone.
``scenarios/identify/paper_baselines.toml`` fits the six friction coefficients (f1 and f2
per axis) to those numbers; :func:`fit_paper_baselines` runs that fit (about a minute on
two cores: 4 starts of a 6-parameter fit over 25 s runs of three controllers).

``reproduce`` must stay quick, so it reads the result from ``paper_baselines.json`` beside
the spec (:func:`shipped`) and only runs the calibrated plant.  Regenerate the file with::

    python -m jibsway.identify.calibration

A slow test checks that a fresh fit gives the shipped values.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from .fit import FitResult, fit
from .spec import load_spec

COMMAND = "python -m jibsway.identify.calibration"


def spec_path() -> Path:
    """``scenarios/identify/paper_baselines.toml`` of the installed package."""
    return Path(str(resources.files("jibsway") / "scenarios" / "identify")) / (
        "paper_baselines.toml"
    )


def result_path() -> Path:
    """``scenarios/identify/paper_baselines.json``: the shipped result of the fit."""
    return spec_path().with_suffix(".json")


@dataclass(frozen=True)
class Calibration:
    """The shipped calibration: the fitted friction and how the fit ended.

    Attributes
    ----------
    values
        The fitted scenario keys (``friction.alpha.f1``, ...) and their values.
    targets
        Per target: ``label``, ``value`` (the paper's), ``sigma``, and the model's value at
        the start and at the fit, as the fit found them.
    """

    values: dict[str, float]
    cost: float
    status: str
    targets: tuple[dict[str, Any], ...]
    starts: tuple[dict[str, Any], ...]
    unidentifiable: tuple[str, ...]
    duration: float
    parameters: dict[str, dict[str, Any]]
    """Per key, ``identify.json``'s entry: value, stderr, start, bounds, identifiable, ..."""

    def overrides(self) -> list[str]:
        """``--set`` arguments that give a scenario the calibrated friction."""
        return [f"{k}={v!r}" for k, v in self.values.items()]


def fit_paper_baselines(workers: int | None = None) -> FitResult:
    """Run the calibration fit of ``paper_baselines.toml``."""
    return fit(load_spec(spec_path()), workers)


def calibration_document(result: FitResult) -> dict[str, Any]:
    """What ``paper_baselines.json`` holds of a fit (no machine-specific paths)."""
    from .. import __version__

    doc = result.to_json()
    return {
        "jibsway_version": __version__,
        "spec": "paper_baselines.toml",
        "regenerate": COMMAND,
        "values": result.values,
        "cost": result.cost,
        "status": result.status,
        "duration": float(result.spec.base["duration"]),
        "targets": [
            {k: t[k] for k in ("label", "value", "sigma", "start", "fitted")}
            for t in doc["targets"]
        ],
        "starts": [{k: s[k] for k in ("x0", "x", "cost", "status")} for s in doc["starts"]],
        "unidentifiable": [d.text for d in result.unidentifiable],
        "parameters": doc["parameters"],
    }


def shipped() -> Calibration:
    """The calibration in ``paper_baselines.json``."""
    data = json.loads(result_path().read_text(encoding="utf-8"))
    return Calibration(
        values={k: float(v) for k, v in data["values"].items()},
        cost=float(data["cost"]),
        status=str(data["status"]),
        targets=tuple(data["targets"]),
        starts=tuple(data["starts"]),
        unidentifiable=tuple(data["unidentifiable"]),
        duration=float(data["duration"]),
        parameters=dict(data["parameters"]),
    )


def main() -> int:
    """Fit and write ``paper_baselines.json`` (``python -m jibsway.identify.calibration``)."""
    from ..output import json_text

    result = fit_paper_baselines()
    path = result_path()
    path.write_text(json_text(calibration_document(result)), encoding="utf-8")
    print(f"wrote {path} ({result.runs} runs in {result.wall:.1f} s, cost {result.cost:.6g})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
