"""The stand-alone jobs, built on the other rooms: tuning (``tune``, Optuna), training the
learned controllers (``training``, ``sb3_vec``), speed (``perf``), the measurement's accuracy
(``accuracy``), the paper's Table 1 (``table1``), the committed artefacts (``reproduce``) and
a results folder rebuilt from its store (``rebuild``). Nothing below imports a job."""
