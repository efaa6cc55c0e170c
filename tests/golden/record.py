"""Record the outputs of every shipped scenario, so engine changes can be held against them.

Run ``python tests/golden/record.py --missing`` after shipping a new scenario: it records the
cases not yet in ``tests/golden/outputs.npz`` and keeps every recorded one as it is.  Without
``--missing`` it rewrites the whole record (only when a change of the numbers is intended and
explained in the commit).  ``tests/test_golden.py``
re-runs the same cases and compares.

Each case is a scenario file and a list of ``--set`` overrides.  Per case the file holds
the SHA-256 of the full output arrays (bit-for-bit check), the full last sample, a
decimated trajectory (every ``DECIMATE``-th sample, for tolerance checks when the scalar
arithmetic changes on purpose), and the status, message and end time.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
OUT = Path(__file__).resolve().parent / "outputs.npz"
DECIMATE = 250

CONTROLLERS = {
    "pd": [],
    "rasmc": [],
    "rasmc-tuned": ["controller.phid=[0.5, 0.5, 0.5, 5.0, 5.0]"],
    "rasmc-consistent": ['controller.variant="consistent"'],
    "smc": [],
    "lqr": [],
    "asrc": [],
    "hsmc": [],
    "lqi": [],
}


def cases() -> list[tuple[str, str, list[str]]]:
    """``(name, scenario path relative to the repository, overrides)`` of every case."""
    out: list[tuple[str, str, list[str]]] = []
    files = sorted((ROOT / "src/jibsway/scenarios/paper").glob("*.toml"))
    files += sorted((ROOT / "src/jibsway/scenarios/effects").glob("*.toml"))
    for f in files:
        rel = str(f.relative_to(ROOT))
        for name, extra in CONTROLLERS.items():
            kind = "rasmc" if name.startswith("rasmc") else name
            out.append(
                (f"{f.parent.name}/{f.stem}/{name}", rel, [f'controller.kind="{kind}"', *extra])
            )
    for f in sorted((ROOT / "examples").glob("*.toml")):
        out.append((f"examples/{f.stem}", str(f.relative_to(ROOT)), []))
    fig2 = "src/jibsway/scenarios/paper/fig2.toml"
    for fig in ("fig2", "fig6", "fig7"):  # must equal the default's record, made before variants
        sets = ['controller.kind="rasmc"', 'controller.variant="published"']
        out.append(
            (f"paper/{fig}/rasmc-published", f"src/jibsway/scenarios/paper/{fig}.toml", sets)
        )
    for fig in ("fig2", "fig6", "fig7"):  # the host path (a Python controller every 40 ms)
        path = f"src/jibsway/scenarios/paper/{fig}.toml"
        out.append((f"paper/{fig}/mpc", path, ['controller.kind="mpc"']))
    for shaper in ("zv", "zvd", "ei"):
        sets = ['controller.kind="pd"', f'reference.shaper="{shaper}"']
        out.append((f"paper/fig2/pd-{shaper}", fig2, sets))
    gym = ROOT / "src/jibsway/scenarios/gym/tower_crane_v0.toml"
    out.append(("gym/tower_crane_v0", str(gym.relative_to(ROOT)), []))
    out.append(
        (
            "paper/fig2/rasmc-dop853",
            "src/jibsway/scenarios/paper/fig2.toml",
            ['controller.kind="rasmc"', 'method="dop853"', "duration=1.0"],
        )
    )
    return out


def arrays(result) -> dict[str, np.ndarray]:
    return {
        "x": result.x,
        "u": result.u,
        "u_cmd": result.u_cmd,
        "z": result.z,
        "sig": result.signals,
    }


def digest(result) -> str:
    h = hashlib.sha256()
    for name, a in arrays(result).items():
        h.update(name.encode())
        h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    return h.hexdigest()


def run(path: str, sets: list[str]):
    from jibsway.engine import simulate
    from jibsway.scenario import load

    scenario = load(ROOT / path, sets)
    return simulate(scenario.system, scenario.options)


def main() -> int:
    store: dict[str, np.ndarray] = {}
    meta: dict[str, dict[str, object]] = {}
    if "--missing" in sys.argv[1:] and OUT.exists():
        old = np.load(OUT)
        meta = json.loads(bytes(old["__meta__"]).decode())
        store = {k: old[k] for k in old.files if k != "__meta__"}
    for name, path, sets in cases():
        if name in meta:
            continue
        result = run(path, sets)
        meta[name] = {
            "path": path,
            "sets": sets,
            "status": result.status.value,
            "message": result.message,
            "samples": int(result.t.size),
            "sha256": digest(result),
        }
        for key, a in arrays(result).items():
            store[f"{name}|{key}|last"] = a[-1]
            store[f"{name}|{key}|every"] = a[::DECIMATE]
        print(f"{name}: {result.status.value}, {result.t.size} samples", file=sys.stderr)
    store["__meta__"] = np.frombuffer(json.dumps(meta, indent=1).encode(), dtype=np.uint8)
    np.savez_compressed(OUT, **store)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1e6:.2f} MB, {len(meta)} cases)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
