"""Tables, HTML pages and plots of a run, written from its stored episodes through
``analysis``: ``report`` (every file of a results folder), ``html_report`` (report.html and
results/index.html), ``plots``, ``fig7`` (the paper's Fig. 7 against a run). A report never runs
anything: it imports nothing of ``running``."""
