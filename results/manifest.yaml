# Every committed artefact, listed once (`pipealign reproduce`, benchmarks/jobs/reproduce.py):
# `command` is pipealign's arguments (the output and an empty store are added when it runs),
# `inputs` what it reads (an artefact is stale when one changed after the commit its
# `provenance` names, or when an artefact it reads is stale), `check` how a regeneration is
# compared with the committed one under benchmarks/analysis/tolerances.py: `episodes` (episodes.csv,
# cell by cell), `calibration` (the files in `compare`), or `none` with the reason.
# Table 1 and the accuracy table read nothing but code: they have no inputs to go stale.
artefacts:
- name: models-ppo
  path: results/models/ppo
  command:
  - train
  - configs/ppo.yaml
  - --seed
  - '0'
  - --seed
  - '1'
  - --seed
  - '2'
  inputs:
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - results/models/ppo/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (5-7
    minutes a seed on 2 cores)'
- name: models-ppo_fast
  path: results/models/ppo_fast
  command:
  - train
  - configs/ppo_fast.yaml
  - --seed
  - '0'
  - --seed
  - '1'
  - --seed
  - '2'
  inputs:
  - configs/ppo_fast.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - results/models/ppo_fast/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (5-7
    minutes a seed on 2 cores)'
- name: models-ppo_seed
  path: results/models/ppo_seed
  command:
  - train
  - configs/ppo_seed.yaml
  - --seed
  - '0'
  - --seed
  - '1'
  - --seed
  - '2'
  inputs:
  - configs/ppo_seed.yaml
  - configs/ppo_fast.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - results/models/ppo_seed/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (5-7
    minutes a seed on 2 cores)'
- name: models-ppo_suite
  path: results/models/ppo_suite
  command:
  - train
  - configs/ppo_suite.yaml
  - --seed
  - '0'
  - --seed
  - '1'
  - --seed
  - '2'
  - --seed
  - '3'
  - --seed
  - '4'
  inputs:
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - results/models/ppo_suite/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (5-7
    minutes a seed on 2 cores)'
- name: models-ppo_suite_tuned
  path: results/models/ppo_suite_tuned
  command:
  - train
  - configs/ppo_suite_tuned.yaml
  inputs:
  - configs/ppo_suite_tuned.yaml
  - configs/tuned/suite/ppo.yaml
  - configs/ppo_suite_history.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/ppo_suite_tuned/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (about
    4 minutes a seed on one core, its learning curve included)'
- name: models-sac_suite_tuned
  path: results/models/sac_suite_tuned
  command:
  - train
  - configs/sac_suite_tuned.yaml
  inputs:
  - configs/sac_suite_tuned.yaml
  - configs/tuned/suite/sac.yaml
  - configs/sac_suite.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/sac_suite_tuned/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (7-8
    minutes a seed on one core: one gradient step per env step; its learning curve included)'
- name: models-ppo_residual
  path: results/models/ppo_residual
  command:
  - train
  - configs/ppo_residual.yaml
  inputs:
  - configs/ppo_residual.yaml
  - configs/tuned/suite/pid_pbvs.yaml
  - configs/ppo_suite_fast.yaml
  - configs/ppo_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/ppo_residual/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (about
    7 minutes a seed on one core, its learning curve included)'
- name: models-ppo_residual_settle
  path: results/models/ppo_residual_settle
  command:
  - train
  - configs/ppo_residual_settle.yaml
  - --seed
  - '0'
  inputs:
  - configs/ppo_residual_settle.yaml
  - configs/ppo_residual.yaml
  - configs/tuned/suite/pid_pbvs.yaml
  - configs/ppo_suite_fast.yaml
  - configs/ppo_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/ppo_residual_settle/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; a pilot seed on no benchmark, committed for its learning curve, and `--stale` retrains
    (about 7 minutes with two seeds sharing the 2 cores, its learning curve included)'
- name: models-ppo_residual_settle_wide
  path: results/models/ppo_residual_settle_wide
  command:
  - train
  - configs/ppo_residual_settle_wide.yaml
  - --seed
  - '0'
  inputs:
  - configs/ppo_residual_settle_wide.yaml
  - configs/ppo_residual_settle.yaml
  - configs/ppo_residual.yaml
  - configs/tuned/suite/pid_pbvs.yaml
  - configs/ppo_suite_fast.yaml
  - configs/ppo_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/ppo_residual_settle_wide/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; a pilot seed on no benchmark, committed for its learning curve, and `--stale` retrains
    (about 7 minutes with two seeds sharing the 2 cores, its learning curve included)'
- name: models-ppo_suite_settle
  path: results/models/ppo_suite_settle
  command:
  - train
  - configs/ppo_suite_settle.yaml
  inputs:
  - configs/ppo_suite_settle.yaml
  - configs/ppo_suite_fast.yaml
  - configs/ppo_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/ppo_suite_settle/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (about
    7 minutes a seed on one core, its learning curve included)'
- name: models-ppo_suite_settle_8m
  path: results/models/ppo_suite_settle_8m
  command:
  - train
  - configs/ppo_suite_settle_8m.yaml
  - --seed
  - '0'
  - --seed
  - '1'
  - --seed
  - '2'
  inputs:
  - configs/ppo_suite_settle_8m.yaml
  - configs/ppo_suite_settle.yaml
  - configs/ppo_suite_fast.yaml
  - configs/ppo_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/ppo_suite_settle_8m/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (about
    13-15 minutes a seed with two seeds sharing the 2 cores, its learning curve included)'
- name: models-ppo_suite_settle_8m_linear
  path: results/models/ppo_suite_settle_8m_linear
  command:
  - train
  - configs/ppo_suite_settle_8m_linear.yaml
  - --seed
  - '0'
  inputs:
  - configs/ppo_suite_settle_8m_linear.yaml
  - configs/ppo_suite_settle_8m.yaml
  - configs/ppo_suite_settle.yaml
  - configs/ppo_suite_fast.yaml
  - configs/ppo_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/ppo_suite_settle_8m_linear/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (about
    13-15 minutes a seed with two seeds sharing the 2 cores, its learning curve included)'
- name: models-ppo_suite_settle_12m_noent
  path: results/models/ppo_suite_settle_12m_noent
  command:
  - train
  - configs/ppo_suite_settle_12m_noent.yaml
  - --seed
  - '0'
  - --seed
  - '1'
  inputs:
  - configs/ppo_suite_settle_12m_noent.yaml
  - configs/ppo_suite_settle_8m_noent.yaml
  - configs/ppo_suite_settle_8m.yaml
  - configs/ppo_suite_settle.yaml
  - configs/ppo_suite_fast.yaml
  - configs/ppo_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  - results/models/ppo_suite_settle_8m_noent/seed0
  - results/models/ppo_suite_settle_8m_noent/seed1
  provenance:
  - results/models/ppo_suite_settle_12m_noent/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; two seeds on no benchmark, committed for their learning curves (the budget past 8M), and
    `--stale` retrains them from the 8M models (about 6 minutes a seed with two seeds sharing the 2 cores)'
- name: models-ppo_suite_settle_12m_noent_lowlr
  path: results/models/ppo_suite_settle_12m_noent_lowlr
  command:
  - train
  - configs/ppo_suite_settle_12m_noent_lowlr.yaml
  - --seed
  - '0'
  - --seed
  - '1'
  inputs:
  - configs/ppo_suite_settle_12m_noent_lowlr.yaml
  - configs/ppo_suite_settle_12m_noent.yaml
  - configs/ppo_suite_settle_8m_noent.yaml
  - configs/ppo_suite_settle_8m.yaml
  - configs/ppo_suite_settle.yaml
  - configs/ppo_suite_fast.yaml
  - configs/ppo_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  - results/models/ppo_suite_settle_8m_noent/seed0
  - results/models/ppo_suite_settle_8m_noent/seed1
  provenance:
  - results/models/ppo_suite_settle_12m_noent_lowlr/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; two seeds on no benchmark, committed for their learning curves, and `--stale` retrains
    them from the 8M models (about 6 minutes a seed with two seeds sharing the 2 cores)'
- name: models-sac_suite_settle
  path: results/models/sac_suite_settle
  command:
  - train
  - configs/sac_suite_settle.yaml
  - --seed
  - '0'
  - --seed
  - '1'
  inputs:
  - configs/sac_suite_settle.yaml
  - configs/sac_suite_fast.yaml
  - configs/sac_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/sac_suite.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/sac_suite_settle/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; two pilot seeds on no benchmark, committed for their learning curves, and `--stale`
    retrains (about 11 minutes a seed with two seeds sharing the 2 cores, its learning curve included)'
- name: models-sac_suite_settle_utd8
  path: results/models/sac_suite_settle_utd8
  command:
  - train
  - configs/sac_suite_settle_utd8.yaml
  - --seed
  - '0'
  inputs:
  - configs/sac_suite_settle_utd8.yaml
  - configs/sac_suite_settle.yaml
  - configs/sac_suite_fast.yaml
  - configs/sac_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/sac_suite.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/sac_suite_settle_utd8/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; a pilot seed on no benchmark, committed for its learning curve alone (no model.zip: it
    settles nothing), and `--stale` retrains (about 15 minutes with two seeds sharing the 2 cores)'
- name: models-sac_suite_settle_utd4
  path: results/models/sac_suite_settle_utd4
  command:
  - train
  - configs/sac_suite_settle_utd4.yaml
  - --seed
  - '0'
  inputs:
  - configs/sac_suite_settle_utd4.yaml
  - configs/sac_suite_settle.yaml
  - configs/sac_suite_fast.yaml
  - configs/sac_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/sac_suite.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/sac_suite_settle_utd4/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; a pilot seed on no benchmark, committed for its learning curve alone (no model.zip: it
    settles nothing), and `--stale` retrains (about 17 minutes with two seeds sharing the 2 cores)'
- name: models-sac_suite_settle_raw
  path: results/models/sac_suite_settle_raw
  command:
  - train
  - configs/sac_suite_settle_raw.yaml
  - --seed
  - '0'
  inputs:
  - configs/sac_suite_settle_raw.yaml
  - configs/sac_suite_settle.yaml
  - configs/sac_suite_fast.yaml
  - configs/sac_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/sac_suite.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/sac_suite_settle_raw/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; a pilot seed on no benchmark, committed for its learning curve alone (no model.zip),
    and `--stale` retrains (about 8 minutes with two seeds sharing the 2 cores)'
- name: models-sac_suite_settle_g98
  path: results/models/sac_suite_settle_g98
  command:
  - train
  - configs/sac_suite_settle_g98.yaml
  - --seed
  - '0'
  inputs:
  - configs/sac_suite_settle_g98.yaml
  - configs/sac_suite_settle.yaml
  - configs/sac_suite_fast.yaml
  - configs/sac_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/sac_suite.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/sac_suite_settle_g98/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; a pilot seed on no benchmark, committed for its learning curve alone (no model.zip),
    and `--stale` retrains (about 8 minutes with two seeds sharing the 2 cores)'
- name: models-sac_suite_settle_raw_lr
  path: results/models/sac_suite_settle_raw_lr
  command:
  - train
  - configs/sac_suite_settle_raw_lr.yaml
  - --seed
  - '0'
  inputs:
  - configs/sac_suite_settle_raw_lr.yaml
  - configs/sac_suite_settle_raw.yaml
  - configs/sac_suite_settle.yaml
  - configs/sac_suite_fast.yaml
  - configs/sac_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/sac_suite.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/sac_suite_settle_raw_lr/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; a pilot seed on no benchmark, committed for its learning curve alone (no model.zip),
    and `--stale` retrains (about 7-10 minutes with two seeds sharing the 2 cores)'
- name: models-sac_suite_settle_raw_lr_utd4
  path: results/models/sac_suite_settle_raw_lr_utd4
  command:
  - train
  - configs/sac_suite_settle_raw_lr_utd4.yaml
  - --seed
  - '0'
  inputs:
  - configs/sac_suite_settle_raw_lr_utd4.yaml
  - configs/sac_suite_settle_raw_lr.yaml
  - configs/sac_suite_settle_raw.yaml
  - configs/sac_suite_settle.yaml
  - configs/sac_suite_fast.yaml
  - configs/sac_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/sac_suite.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/sac_suite_settle_raw_lr_utd4/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; a pilot seed on no benchmark, committed for its learning curve alone (no model.zip),
    and `--stale` retrains (about 7-10 minutes with two seeds sharing the 2 cores)'
- name: models-ppo_suite_settle_8m_noent
  path: results/models/ppo_suite_settle_8m_noent
  command:
  - train
  - configs/ppo_suite_settle_8m_noent.yaml
  - --seed
  - '0'
  - --seed
  - '1'
  - --seed
  - '2'
  - --seed
  - '3'
  - --seed
  - '4'
  inputs:
  - configs/ppo_suite_settle_8m_noent.yaml
  - configs/ppo_suite_settle_8m.yaml
  - configs/ppo_suite_settle.yaml
  - configs/ppo_suite_fast.yaml
  - configs/ppo_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/ppo_suite_settle_8m_noent/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (about
    12-19 minutes a seed with two seeds sharing the 2 cores, its learning curve included)'
- name: models-ppo_suite_fast
  path: results/models/ppo_suite_fast
  command:
  - train
  - configs/ppo_suite_fast.yaml
  - --seed
  - '0'
  - --seed
  - '1'
  - --seed
  - '2'
  inputs:
  - configs/ppo_suite_fast.yaml
  - configs/ppo_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/ppo_suite_fast/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (about
    9 minutes a seed with two seeds sharing the 2 cores, its learning curve included)'
- name: models-ppo_suite_fast_measured
  path: results/models/ppo_suite_fast_measured
  command:
  - train
  - configs/ppo_suite_fast_measured.yaml
  inputs:
  - configs/ppo_suite_fast_measured.yaml
  - configs/parts/suite_training.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/ppo_suite_fast_measured/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (about
    9 minutes a seed with two seeds sharing the 2 cores, its learning curve included)'
- name: models-ppo_suite_settle_old_conditions
  path: results/models/ppo_suite_settle_old_conditions
  command:
  - train
  - configs/ppo_suite_settle_old_conditions.yaml
  inputs:
  - configs/ppo_suite_settle_old_conditions.yaml
  - configs/ppo_suite_settle.yaml
  - configs/ppo_suite_fast.yaml
  - configs/ppo_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/ppo_suite_settle_old_conditions/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (about
    10 minutes a seed with two seeds sharing the 2 cores, its learning curve included)'
- name: models-sac_suite_tuned_tanh
  path: results/models/sac_suite_tuned_tanh
  command:
  - train
  - configs/sac_suite_tuned_tanh.yaml
  inputs:
  - configs/sac_suite_tuned_tanh.yaml
  - configs/sac_suite_tuned.yaml
  - configs/tuned/suite/sac.yaml
  - configs/sac_suite.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/sac_suite_tuned_tanh/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (about
    8 minutes a seed on one core, its learning curve included)'
- name: models-ppo_suite_history
  path: results/models/ppo_suite_history
  command:
  - train
  - configs/ppo_suite_history.yaml
  inputs:
  - configs/ppo_suite_history.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - results/models/ppo_suite_history/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (about 5 minutes a seed on one core)'
- name: models-recurrent_ppo_suite
  path: results/models/recurrent_ppo_suite
  command:
  - train
  - configs/recurrent_ppo_suite.yaml
  inputs:
  - configs/recurrent_ppo_suite.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - results/models/recurrent_ppo_suite/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; the benchmarks that use the model are what is checked, and `--stale` retrains (about
    17 minutes a seed with a core to itself, 36 minutes sharing 2 cores five ways)'
- name: tuned-pid_pbvs
  path: configs/tuned/pid_pbvs.yaml
  command:
  - tune
  - configs/tune.yaml
  - --controller
  - pid_pbvs
  out: file
  inputs:
  - configs/tune.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - configs/tuned/pid_pbvs.yaml
  check: none
  why_not_checked: 'a tuning study is a search: an ulp in one trial''s score changes the sampler''s next
    choice, so another machine finds other (equally good) parameters; the benchmarks that read the tuned
    file are what is checked, and `--stale` reruns the study (about an hour on 2 cores)'
- name: tuned-ibvs
  path: configs/tuned/ibvs.yaml
  command:
  - tune
  - configs/tune.yaml
  - --controller
  - ibvs
  out: file
  inputs:
  - configs/tune.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - configs/tuned/ibvs.yaml
  check: none
  why_not_checked: 'a tuning study is a search: an ulp in one trial''s score changes the sampler''s next
    choice, so another machine finds other (equally good) parameters; the benchmarks that read the tuned
    file are what is checked, and `--stale` reruns the study (about an hour on 2 cores)'
- name: tuned-mpc
  path: configs/tuned/mpc.yaml
  command:
  - tune
  - configs/tune.yaml
  - --controller
  - mpc
  out: file
  inputs:
  - configs/tune.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - configs/tuned/mpc.yaml
  check: none
  why_not_checked: 'a tuning study is a search: an ulp in one trial''s score changes the sampler''s next
    choice, so another machine finds other (equally good) parameters; the benchmarks that read the tuned
    file are what is checked, and `--stale` reruns the study (about an hour on 2 cores)'
- name: tuned-suite-pid_pbvs
  path: configs/tuned/suite/pid_pbvs.yaml
  command:
  - tune
  - configs/tune_suite.yaml
  - --controller
  - pid_pbvs
  out: file
  inputs:
  - configs/tune_suite.yaml
  - configs/suite.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - configs/tuned/suite/pid_pbvs.yaml
  check: none
  why_not_checked: 'a tuning study is a search: an ulp in one trial''s score changes the sampler''s next
    choice, so another machine finds other (equally good) parameters; the benchmarks that read the tuned
    file are what is checked, and `--stale` reruns the study (about an hour on 2 cores)'
- name: tuned-suite-ibvs
  path: configs/tuned/suite/ibvs.yaml
  command:
  - tune
  - configs/tune_suite.yaml
  - --controller
  - ibvs
  out: file
  inputs:
  - configs/tune_suite.yaml
  - configs/suite.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - configs/tuned/suite/ibvs.yaml
  check: none
  why_not_checked: 'a tuning study is a search: an ulp in one trial''s score changes the sampler''s next
    choice, so another machine finds other (equally good) parameters; the benchmarks that read the tuned
    file are what is checked, and `--stale` reruns the study (about an hour on 2 cores)'
- name: tuned-suite-mpc
  path: configs/tuned/suite/mpc.yaml
  command:
  - tune
  - configs/tune_suite.yaml
  - --controller
  - mpc
  out: file
  inputs:
  - configs/tune_suite.yaml
  - configs/suite.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - configs/tuned/suite/mpc.yaml
  check: none
  why_not_checked: 'a tuning study is a search: an ulp in one trial''s score changes the sampler''s next
    choice, so another machine finds other (equally good) parameters; the benchmarks that read the tuned
    file are what is checked, and `--stale` reruns the study (about an hour on 2 cores)'
- name: tuned-suite-ppo
  path: configs/tuned/suite/ppo.yaml
  command:
  - tune
  - configs/tune_suite.yaml
  - --controller
  - ppo
  - --recipe
  - configs/ppo_suite_history.yaml
  out: file
  inputs:
  - configs/tune_suite.yaml
  - configs/suite.yaml
  - configs/parts/env_lunette.yaml
  - configs/ppo_suite_history.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  provenance:
  - configs/tuned/suite/ppo.yaml
  check: none
  why_not_checked: 'a study of a learned recipe is a search over training runs: an ulp in one trial''s
    training changes its policy, its score and the sampler''s next choice; the models trained from the
    tuned recipe are what the suite checks, and `--stale` reruns the study (about an hour on one core)'
- name: tuned-suite-sac
  path: configs/tuned/suite/sac.yaml
  command:
  - tune
  - configs/tune_suite.yaml
  - --controller
  - sac
  - --recipe
  - configs/sac_suite.yaml
  out: file
  inputs:
  - configs/tune_suite.yaml
  - configs/suite.yaml
  - configs/parts/env_lunette.yaml
  - configs/sac_suite.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  provenance:
  - configs/tuned/suite/sac.yaml
  check: none
  why_not_checked: 'a study of a learned recipe is a search over training runs: an ulp in one trial''s
    training changes its policy, its score and the sampler''s next choice; the models trained from the
    tuned recipe are what the suite checks, and `--stale` reruns the study (about an hour on one core)'
- name: quick
  path: results/quick
  command:
  - bench
  - configs/quick.yaml
  inputs:
  - configs/quick.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - results/quick/run.json
  check: episodes
- name: paper
  path: results/paper
  command:
  - bench
  - configs/paper.yaml
  inputs:
  - configs/paper.yaml
  - configs/parts/controllers.yaml
  - configs/parts/env_lunette.yaml
  - results/models/ppo
  provenance:
  - results/paper/run.json
  check: episodes
- name: random
  path: results/random
  command:
  - bench
  - configs/random.yaml
  inputs:
  - configs/random.yaml
  - configs/parts/controllers.yaml
  - configs/parts/env_lunette.yaml
  - results/models/ppo
  provenance:
  - results/random/run.json
  check: episodes
- name: robustness
  path: results/robustness
  command:
  - bench
  - configs/robustness.yaml
  inputs:
  - configs/robustness.yaml
  - configs/parts/controllers.yaml
  - configs/parts/env_lunette.yaml
  - results/models/ppo
  provenance:
  - results/robustness/run.json
  check: episodes
- name: geometry
  path: results/geometry
  command:
  - bench
  - configs/geometry.yaml
  inputs:
  - configs/geometry.yaml
  - configs/parts/controllers.yaml
  - configs/parts/env_lunette.yaml
  - results/models/ppo
  provenance:
  - results/geometry/run.json
  check: episodes
- name: calibrated_servoing
  path: results/calibrated_servoing
  command:
  - bench
  - configs/calibrated_servoing.yaml
  inputs:
  - configs/calibrated_servoing.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - results/calibrated_servoing/run.json
  check: episodes
- name: ibvs_interaction
  path: results/ibvs_interaction
  command:
  - bench
  - configs/ibvs_interaction.yaml
  inputs:
  - configs/ibvs_interaction.yaml
  - configs/paper.yaml
  - configs/parts/controllers.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - results/ibvs_interaction/run.json
  check: episodes
- name: seed_fig7
  path: results/seed_fig7
  command:
  - bench
  - configs/seed_fig7.yaml
  inputs:
  - configs/seed_fig7.yaml
  - results/models/ppo_seed
  - docs/fig7_digitized.csv
  provenance:
  - results/seed_fig7/run.json
  check: episodes
- name: paper_tuned
  path: results/paper_tuned
  command:
  - bench
  - configs/paper_tuned.yaml
  inputs:
  - configs/paper_tuned.yaml
  - configs/parts/env_lunette.yaml
  - configs/tuned/pid_pbvs.yaml
  - configs/tuned/ibvs.yaml
  - configs/tuned/mpc.yaml
  provenance:
  - results/paper_tuned/run.json
  check: episodes
- name: random_tuned
  path: results/random_tuned
  command:
  - bench
  - configs/random_tuned.yaml
  inputs:
  - configs/random_tuned.yaml
  - configs/parts/env_lunette.yaml
  - configs/tuned/pid_pbvs.yaml
  - configs/tuned/ibvs.yaml
  - configs/tuned/mpc.yaml
  provenance:
  - results/random_tuned/run.json
  check: episodes
- name: random_ppo_fast
  path: results/random_ppo_fast
  command:
  - bench
  - configs/random_ppo_fast.yaml
  inputs:
  - configs/random_ppo_fast.yaml
  - configs/random.yaml
  - configs/parts/controllers.yaml
  - configs/parts/env_lunette.yaml
  - results/models/ppo
  - results/models/ppo_fast
  provenance:
  - results/random_ppo_fast/run.json
  check: episodes
- name: suite
  path: results/suite
  command:
  - bench
  - configs/suite.yaml
  inputs:
  - configs/suite.yaml
  - configs/parts/env_lunette.yaml
  - configs/tuned/suite/pid_pbvs.yaml
  - configs/tuned/suite/ibvs.yaml
  - configs/tuned/suite/mpc.yaml
  - results/models/ppo_suite_settle_8m_noent
  - results/models/sac_suite_tuned
  - results/models/ppo_residual
  provenance:
  - results/suite/run.json
  check: episodes
- name: ablation_learned
  path: results/ablation_learned
  command:
  - bench
  - configs/ablation_learned.yaml
  inputs:
  - configs/ablation_learned.yaml
  - configs/suite.yaml
  - configs/parts/env_lunette.yaml
  - configs/tuned/suite/mpc.yaml
  - results/models/ppo_suite
  - results/models/ppo_suite_history
  - results/models/ppo_suite_tuned
  - results/models/recurrent_ppo_suite
  - results/models/sac_suite_tuned
  - results/models/sac_suite_tuned_tanh
  - results/models/ppo_suite_fast_measured
  - results/models/ppo_suite_fast
  - results/models/ppo_suite_settle
  - results/models/ppo_suite_settle_old_conditions
  - results/models/ppo_suite_settle_8m
  - results/models/ppo_suite_settle_8m_noent/seed0
  - results/models/ppo_suite_settle_8m_noent/seed1
  - results/models/ppo_suite_settle_8m_noent/seed2
  - results/models/ppo_residual
  - configs/tuned/suite/pid_pbvs.yaml
  provenance:
  - results/ablation_learned/run.json
  check: episodes
- name: teaching
  path: results/teaching
  command:
  - bench
  - configs/teaching.yaml
  inputs:
  - configs/teaching.yaml
  - configs/parts/env_lunette.yaml
  - configs/tuned/suite/pid_pbvs.yaml
  - configs/tuned/suite/ibvs.yaml
  - configs/tuned/suite/mpc.yaml
  provenance:
  - results/teaching/run.json
  check: episodes
- name: table1
  path: results/calibration
  command:
  - table1
  inputs: []
  provenance:
  - results/calibration/table1.json
  check: calibration
  compare:
  - table1.json
  - table1.csv
- name: table1-realistic
  path: results/calibration
  command:
  - table1
  - --world
  - realistic
  inputs: []
  provenance:
  - results/calibration/table1_realistic.json
  check: calibration
  compare:
  - table1_realistic.json
  - table1_realistic.csv
- name: accuracy-realistic
  path: results/accuracy
  command:
  - accuracy
  - --world
  - realistic
  - --frames
  - '20'
  inputs: []
  provenance:
  - results/accuracy/accuracy_realistic.json
  check: calibration
  compare:
  - accuracy_realistic.json
- name: index
  path: results/index.html
  command:
  - index
  - results
  inputs:
  - results/quick
  - results/paper
  - results/random
  - results/robustness
  - results/geometry
  - results/calibrated_servoing
  - results/ibvs_interaction
  - results/seed_fig7
  - results/paper_tuned
  - results/random_tuned
  - results/random_ppo_fast
  - results/suite
  provenance: []
  check: none
  out: none
  why_not_checked: 'a page ranking the controllers across the results folders, built from their aggregate.csv
    files (every bench into results/ rebuilds it): the folders are what is checked'
- name: perf-small_runs
  path: results/perf/small_runs.json
  command:
  - perf
  - --small-runs
  - '7'
  inputs:
  - configs/quick.yaml
  - configs/parts/env_lunette.yaml
  provenance:
  - results/perf/small_runs.json
  check: none
  why_not_checked: 'wall and CPU times are the machine''s and its hour''s, not the code''s alone (this
    machine''s speed drifts by up to twice for the same work): nothing to compare within a tolerance;
    the record keeps every run, its load and its CPU time, and `--stale` measures again (about 1.5 minutes)'
  out: file
- name: models-sac_suite_settle_raw_ent
  path: results/models/sac_suite_settle_raw_ent
  command:
  - train
  - configs/sac_suite_settle_raw_ent.yaml
  - --seed
  - '0'
  - --seed
  - '1'
  inputs:
  - configs/sac_suite_settle_raw_ent.yaml
  - configs/sac_suite_settle_raw.yaml
  - configs/sac_suite_settle.yaml
  - configs/sac_suite_fast.yaml
  - configs/sac_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/sac_suite.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/sac_suite_settle_raw_ent/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; two pilot seeds on no benchmark, committed for their learning curves alone (no
    model.zip), and `--stale` retrains (about 7 minutes with the two seeds sharing the 2 cores)'
- name: models-ppo_suite_dagger_mpc
  path: results/models/ppo_suite_dagger_mpc
  command:
  - train
  - configs/ppo_suite_dagger_mpc.yaml
  - --seed
  - '0'
  - --seed
  - '1'
  inputs:
  - configs/ppo_suite_dagger_mpc.yaml
  - configs/tuned/suite/mpc.yaml
  - configs/ppo_suite_settle_8m_noent.yaml
  - configs/ppo_suite_settle_8m.yaml
  - configs/ppo_suite_settle.yaml
  - configs/ppo_suite_fast.yaml
  - configs/ppo_suite_v2.yaml
  - configs/parts/suite_training.yaml
  - configs/ppo_suite.yaml
  - configs/ppo.yaml
  - configs/parts/env_lunette.yaml
  - configs/tune_suite.yaml
  - configs/suite.yaml
  provenance:
  - results/models/ppo_suite_dagger_mpc/seed*/run.json
  check: none
  why_not_checked: 'training is chaotic in the last bit: another BLAS or CPU trains another policy from
    the same seed; two pilot seeds on no benchmark yet, committed for their curves and models, and
    `--stale` retrains (about 21-23 minutes a seed with two seeds sharing the 2 cores, 17-19 of them
    the imitation)'
