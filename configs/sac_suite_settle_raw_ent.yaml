# sac_suite_settle_raw.yaml with the entropy coefficient fixed at 0.02 (the value SB3's automatic
# coefficient had reached at the raw pilot's peak, 500k steps, before it drifted down and the
# curve fell back), on 1.5M steps, keeping each seed's best curve point (chosen on the tuning
# split only). Pilot seeds 0 and 1, side by side: the raw pilot's peak was one seed's.
# Train: pipealign train configs/sac_suite_settle_raw_ent.yaml --seed N  ->  runs/train/sac_suite_settle_raw_ent/seed<N>/
include: [sac_suite_settle_raw.yaml]
name: sac_suite_settle_raw_ent
sac: {ent_coef: 0.02}
train: {total_timesteps: 1500000}
curve: {keep: best}
