"""The harness, by role; each room is a subpackage and says what it may know.

``spec``      what a run is: the config schemas and the scenarios a config freezes
``analysis``  pure functions of stored episodes: metrics, statistics, summaries, the suite's
              tables, what "the same result" means on another machine
``running``   how a run is done: the runner and its workers, the episode store, provenance
``reports``   tables, HTML and plots written from analysis results; they never run anything
``jobs``      the stand-alone jobs built on the rest: tune, train, perf, accuracy, Table 1,
              reproduce, rebuilding a results folder's report

The floors, top to bottom: ``jobs`` > ``reports | running`` > ``analysis`` > ``spec``
(``pyproject.toml``'s import contracts; ``docs/design.md`` draws them).
"""
