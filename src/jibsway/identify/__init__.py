"""``jibsway identify``: fit plant parameters to recorded runs or to metric targets.

:func:`~jibsway.identify.spec.load_spec` reads a spec, :func:`~jibsway.identify.fit.fit`
fits it and returns a :class:`~jibsway.identify.fit.FitResult`.  Importing this package
loads neither scipy nor numba.
"""
