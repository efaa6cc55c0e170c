"""``jibsway reproduce``: the paper's Section 5, run again, claim by claim.

- :mod:`~jibsway.reproduce.runs`: the runs (fig2 with the four controllers and the
  variants, the ablations, fig6, fig7, the long runs, the calibrated plant):
  :func:`run_all` returns a :class:`Reproduction`.
- :mod:`~jibsway.reproduce.claims`: one function per claim, C1 to C11
  (:data:`~jibsway.reproduce.claims.CLAIMS`), and :func:`evaluate_claims`.
- :mod:`~jibsway.reproduce.report`: ``table2.csv``, ``table2.md`` and ``REPORT.md``.
- :mod:`~jibsway.reproduce.probes`: signals, the Lyapunov function (34) and other
  looks into a run that the report uses; :mod:`~jibsway.reproduce.text`: how numbers
  are written (a time never reached is NaN in numbers and "never" in text).

Every number of the report comes from the runs; nothing is typed in.
"""

from .claims import CLAIMS, Claim, evaluate_claims
from .report import report_md, table2_csv, table2_md
from .runs import CONTROLLERS, VARIANTS, Reproduction, Run, run_all, scenario_dir

__all__ = [
    "CLAIMS",
    "CONTROLLERS",
    "VARIANTS",
    "Claim",
    "Reproduction",
    "Run",
    "evaluate_claims",
    "report_md",
    "run_all",
    "scenario_dir",
    "table2_csv",
    "table2_md",
]
