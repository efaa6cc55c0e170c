"""What the campaign commands (sweep, league, tune, identify) share, under public names.

:mod:`~jibsway.campaign.spec` reads a campaign spec (a base scenario, its controllers,
``[set]``, ``[vary]``, the draws) into the runs it stands for;
:mod:`~jibsway.campaign.runner` runs them in chunks that fill whole lane blocks, on local
threads or a Dask cluster, resumable, into ``runs.parquet``;
:mod:`~jibsway.campaign.report` writes ``summary.md`` and the derived quantities;
:mod:`~jibsway.campaign.figures` saves figures; :mod:`~jibsway.campaign.options` holds the
command-line options every campaign command takes.  The command packages build on these
and never import each other.
"""
