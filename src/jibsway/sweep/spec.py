"""The sweep command's spec: a campaign spec as :mod:`jibsway.campaign.spec` reads it.

A sweep runs its spec's runs as they are, so its spec is the campaign spec itself; the
names here are the ones the sweep's users reach for.
"""

from __future__ import annotations

from ..campaign.spec import ControllerChoice, RunSpec, SweepSpec, load_spec

__all__ = ["ControllerChoice", "RunSpec", "SweepSpec", "load_spec"]
