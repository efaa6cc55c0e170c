"""``jibsway tune``: tune a controller's gains over Monte Carlo draws with optuna.

:func:`~jibsway.tune.spec.load_spec` reads a spec and
:func:`~jibsway.tune.study.run_tune` runs (or resumes) its study.  optuna is an optional
dependency (``pip install ".[tune]"`` in a clone), imported only when a tune runs.
"""
