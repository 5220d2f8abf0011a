"""The stand-alone jobs, built on the other rooms: a config run into a results folder, its dry
run and a folder rebuilt from the store (``bench``), what a config can name (``catalog``),
tuning (``tune``, Optuna), training the learned controllers (``training``, ``sb3_vec``), speed
(``perf``), the measurement's accuracy (``accuracy``), the paper's Table 1 (``table1``) and the
committed artefacts (``reproduce``). Nothing below imports a job."""
