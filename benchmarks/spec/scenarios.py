"""The scenarios a config freezes: its base list, its variants (the tasks of a suite) and each
variant's scenarios with their faults, truth lens and drawn conditions. Pure functions of the
config: every room reads them, and nothing here runs an episode."""

from __future__ import annotations

import numpy as np

from pipealign.benchmarks.spec.config import BenchConfig, Variant
from pipealign.envs.world.conditions import apply_conditions
from pipealign.envs.world.scenario import Scenario, random_scenarios


def horizon_s(cfg: BenchConfig) -> float:
    _, dt, steps, _ = cfg.env.plant()
    return dt * steps


def scenarios(cfg: BenchConfig) -> list[Scenario]:
    """The frozen scenario list of a config (before variants add their faults)."""
    spec, h = cfg.scenarios, horizon_s(cfg)
    if spec.kind == "paper":
        base = cfg.env.paper_scenario()
        out = [base.model_copy(update={"id": "paper-noiseless", "noise_scale": 0.0})]
        seeds = np.random.SeedSequence(spec.master_seed).generate_state(2 * spec.noisy_runs)
        for i in range(spec.noisy_runs):
            out.append(base.model_copy(update={"id": f"paper-noisy-{i:02d}",
                                               "noise_seed": int(seeds[2 * i]) % 2**31,
                                               "plant_seed": int(seeds[2 * i + 1]) % 2**31}))
        return out
    return list(random_scenarios(spec.n, spec.master_seed, h, spec.radius_mm,
                                 spec.step_radius_mm).scenarios)


def variants(cfg: BenchConfig) -> list[Variant]:
    return cfg.variants or [Variant(label="base")]


def variant_scenarios(cfg: BenchConfig, var: Variant) -> list[Scenario]:
    """The scenarios a variant (a task) runs: the config's, with the variant's faults and truth
    lens added and its conditions drawn per scenario (keyed by the split's master seed and the
    scenario's index: another split draws other conditions from the same ranges)."""
    out = []
    for i, sc in enumerate(scenarios(cfg)):
        if var.faults:
            sc = Scenario.model_validate({**sc.model_dump(mode="json"),
                                          "faults": [*sc.model_dump(mode="json")["faults"],
                                                     *var.faults]})
        if var.truth_lens is not None:
            sc = sc.model_copy(update={"truth_lens": var.truth_lens})
        if var.conditions is not None:
            sc = apply_conditions(var.conditions, sc, [cfg.scenarios.master_seed, i], horizon_s(cfg))
        out.append(sc)
    return out
