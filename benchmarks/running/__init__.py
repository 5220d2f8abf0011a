"""How a run is done: the runner (``runner``: every task of a config, in worker processes or on
Ray), its workers (``workers``: forkserver, the controller registry handed over), the episode
store (``store``) and the provenance recorded with every result (``provenance``). It reads
``spec`` and ``analysis``, never ``reports``."""
