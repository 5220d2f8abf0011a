"""Pure functions of stored episodes: the metrics of a trajectory (``metrics``), one row per
episode (``episodes``), the statistics (``stats``), per-cell summaries (``summary``), the
normalized aggregate (``aggregate``), the suite's per-task tables (``suite``) and the
cross-machine tolerances (``tolerances``). It may read a config (``spec``); it never runs an
episode (no ``running``) and never writes a report (no ``reports``)."""
