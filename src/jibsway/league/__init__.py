"""A fair league of controllers: a sweep on shared draws, then paired statistics.

``jibsway league SPEC --out DIR`` runs every controller of SPEC on the same random
draws (a campaign: :mod:`jibsway.campaign`), and compares them draw by draw: the median of
each metric with its bootstrap interval (``league.csv``), the paired differences of every
two controllers with their interval and Wilcoxon p (``pairs.csv``), and a ranking on a
composite cost (``league.md``).  See :mod:`jibsway.league.spec` for the keys and
:mod:`jibsway.league.compute` for the statistics.
"""
