"""``pipealign verify``: does an entry folder of ``pipealign evaluate`` hold what its controller
makes? A seeded random share of its episodes is rerun from the source its ``run.json`` names
(``entry.source``, refused unless the file's SHA-256 is still ``entry.source_sha256``), in a
temporary store (nothing stored before is reused), and each rerun episode's row is compared
with the folder's ``episodes.csv`` under the tolerances of ``analysis/tolerances.py``, the
same comparison ``pipealign reproduce`` makes of a regenerated table. The bounds the rows are
scored against are the suite's committed ones (``entry.suite.results``), never the folder's:
an edited bound would otherwise move its score unseen.

Every row of the folder is checked against the config's tasks (an episode missing, added or
twice is a disagreement), the sample is rerun, and the result goes into the folder's
``run.json`` as ``verified``: what was sampled (share, seed, episodes), the result, the digest
of the ``episodes.csv`` it checked, and the commit and version that checked it.
``pipealign leaderboard`` marks an entry verified only while that record says it agreed and
the digest is still its ``episodes.csv``'s (:func:`verified`).

The record is a statement of whoever ran verify: a maintainer who receives a folder runs
verify themselves, with a seed the sender cannot know in advance (the default draws one).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import random
import secrets
import tempfile
import time
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

from pipealign.benchmarks.analysis import tolerances as T
from pipealign.benchmarks.analysis.episodes import (
    COLUMNS,
    episode_row,
    lunette_limits,
    rows_from_csv,
    tracking_references,
)
from pipealign.benchmarks.reports.report import csv_text
from pipealign.benchmarks.running import runner
from pipealign.benchmarks.running.provenance import git_state
from pipealign.benchmarks.running.store import episode_path, load_episode, store_episode
from pipealign.benchmarks.spec.config import BenchConfig
from pipealign.benchmarks.spec.scenarios import scenarios as split_scenarios
from pipealign.benchmarks.spec.scenarios import variant_scenarios, variants
from pipealign.controllers import controller_class
from pipealign.controllers.registry import source_digest
from pipealign.envs.files import atomic_write, strict_json
from pipealign.envs.world.scenario import ScenarioSet

DEFAULT_SHARE = 0.05
# A sample under this many episodes runs in this process by default: starting workers costs
# more than they save there (24 episodes on this 2-core box at load 7: 39 s here, 70 s in two).
IN_PROCESS = 60


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _read_csv(path: Path) -> list[dict[str, str]]:
    try:
        with open(path, newline="") as f:
            return list(csv.DictReader(f))
    except OSError as exc:
        raise ValueError(f"{path}: cannot read it ({exc.strerror or exc})") from None


def row_key(r) -> tuple[str, str, str, int]:
    return (r["variant"], r["controller"], r["scenario"], int(float(r["training_seed"] or 0)))


def _where(key) -> str:
    return "/".join(map(str, key))


def entry_record(folder: Path) -> tuple[dict, dict]:
    """The folder's ``run.json`` and its ``entry`` section; ValueError naming what is missing."""
    path = Path(folder) / "run.json"
    try:
        run = json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{folder}: no run.json (not a folder of pipealign evaluate)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read it ({exc})") from None
    entry = run.get("entry") if isinstance(run, dict) else None
    if not isinstance(entry, dict) or not isinstance(run.get("config"), dict):
        raise ValueError(f"{path}: no entry section (not a folder of pipealign evaluate)")
    return run, entry


def checked_source(entry: dict, path: Path) -> Path:
    """The entry's source file, refused (ValueError) unless its SHA-256 is the recorded one:
    checked before it is imported, so an edited file never runs."""
    source, want = entry.get("source"), entry.get("source_sha256")
    if not source or not want:
        raise ValueError(f"{path}: its entry records no source file and digest (a class defined "
                         "in a notebook): only an entry from a file or a module can be verified")
    src = Path(source)
    try:
        got = _sha256(src)
    except OSError as exc:
        raise ValueError(f"{path}: the entry's source {src} cannot be read ({exc.strerror or exc}): "
                         "verify needs the file the entry was evaluated with") from None
    if got != want:
        raise ValueError(f"{src}: its SHA-256 is {got[:16]}..., not the {want[:16]}... the entry "
                         "was evaluated with: the source changed since (restore that file to verify)")
    return src


def entry_config(run: dict, entry: dict, source: Path) -> BenchConfig:
    """The entry's config as it ran, its controller named by the checked source file where its
    spec names a file (a spec relative to the folder it was evaluated in reads the same file
    from anywhere); ValueError when its scenarios are no longer the ones it ran."""
    from pydantic import ValidationError

    doc = json.loads(json.dumps(run["config"]))
    spec = doc["controllers"][0]["name"]
    where, _, cls = spec.rpartition(":")
    if where.endswith(".py") and cls:
        doc["controllers"][0]["name"] = f"{source.resolve()}:{cls}"
    try:
        cfg = BenchConfig.model_validate(doc)
    except ValidationError as exc:
        raise ValueError(f"run.json: config: {exc.errors()[0]['msg']}") from None
    here = ScenarioSet(name=cfg.name, scenarios=tuple(split_scenarios(cfg))).content_hash
    if here != run.get("scenario_hash"):
        raise ValueError(f"run.json: its episodes ran other scenarios ({run.get('scenario_hash')}) "
                         f"than its config draws here ({here}): another version's entry")
    return cfg


def suite_bounds(entry: dict, results: Path | None) -> tuple[Path, dict]:
    """The suite's committed time-optimal bounds per (task, scenario), from the committed
    folder the entry was ranked against (``results`` overrides the recorded one)."""
    suite = entry.get("suite") or {}
    folder = Path(results or suite.get("results") or "")
    try:
        committed = json.loads((folder / "run.json").read_text())
    except (OSError, ValueError):
        raise ValueError(f"{folder}: not the suite's committed results folder (no run.json): "
                         "name it with --results") from None
    if suite.get("config_hash") and committed.get("config_hash") != suite["config_hash"]:
        raise ValueError(f"{folder}: made from suite config {committed.get('config_hash')}, the "
                         f"entry was ranked on {suite['config_hash']}: name the right --results")
    out = {}
    for r in rows_from_csv(_read_csv(folder / "episodes.csv")):
        out.setdefault((r["variant"], r["scenario"]), [r["oracle_settling_s"], r["oracle_recovery_s"]])
    return folder, out


def tolerance_context(cfg: BenchConfig) -> dict:
    """What :func:`tolerances.compare_episode_rows` needs of ``cfg`` (as ``pipealign reproduce``
    gives it): the control period per task, per (task, scenario) each segment's last settling
    time (its length less the dwell), and the tasks scored on tracking."""
    periods, boundaries = {}, {}
    for var in variants(cfg):
        _, dt, steps, _ = cfg.variant_env(var).plant()
        periods[var.label], horizon = dt, dt * steps
        for sc in variant_scenarios(cfg, var):
            starts = list(sc.segment_starts_s(horizon))
            boundaries[(var.label, sc.id)] = [e - s - cfg.metrics.dwell_s
                                              for s, e in zip(starts, [*starts[1:], horizon], strict=True)]
    return {"period_s": periods, "boundaries_s": boundaries,
            "tracking_variants": [v.label for v in variants(cfg) if v.score == "tracking"]}


def sample(keys: list, share: float, seed: int) -> list:
    """A seeded random ``share`` of ``keys`` (at least one), in ``keys``' order."""
    n = min(len(keys), max(1, math.ceil(share * len(keys))))
    chosen = set(random.Random(seed).sample(range(len(keys)), n))
    return [k for i, k in enumerate(keys) if i in chosen]


def rerun(cfg: BenchConfig, todo: list, bounds: dict, workers: int) -> list[dict[str, str]]:
    """The rows of ``todo`` (tasks of ``cfg``) run again in a temporary store, written and read
    back as ``episodes.csv`` writes them (six decimals)."""
    limits, references = lunette_limits(cfg), tracking_references(cfg)
    with tempfile.TemporaryDirectory(prefix="pipealign-verify-") as tmp, \
            runner.EpisodePool(workers) as pool:
        rows = []
        for task, result in zip(todo, pool.map(todo), strict=True):
            path = episode_path(Path(tmp), cfg.config_hash, task.key)
            store_episode(path, result)  # no store key: nothing else reads this store
            rows.append(episode_row(task.key, load_episode(path), bounds, cfg, limits, references))
    return list(csv.DictReader(io.StringIO(csv_text(rows, COLUMNS))))


def verify(folder: str | Path, share: float = DEFAULT_SHARE, seed: int | None = None,
           results: str | Path | None = None, workers: int | None = None,
           argv: list[str] | None = None) -> dict:
    """Verify ``folder`` (the module's docstring) and record the result in its ``run.json``;
    returns that record (``agreed``, ``disagreed``: the episodes that did not, ``lines``: the
    deviations, one line each)."""
    if not 0 < share <= 1:
        raise ValueError(f"--share: a share of the episodes above 0 and at most 1, got {share}")
    started = time.monotonic()
    folder = Path(folder)
    run, entry = entry_record(folder)
    source = checked_source(entry, folder / "run.json")
    cfg = entry_config(run, entry, source)
    cls_digest = source_digest(controller_class(cfg.controllers[0].name))
    if cls_digest != entry["source_sha256"]:  # the class loaded from elsewhere than the file
        raise ValueError(f"{cfg.controllers[0].name}: its class's source is not {source} as "
                         "evaluated (another module of that name is imported first)")
    committed, bounds = suite_bounds(entry, Path(results) if results else None)
    csv_path = folder / "episodes.csv"
    digest = _sha256(csv_path) if csv_path.is_file() else None
    held = _read_csv(csv_path)
    tasks = {t.key: t for t in runner.tasks(cfg)}
    counted: dict = {}
    for r in held:
        try:
            counted[row_key(r)] = counted.get(row_key(r), 0) + 1
        except (KeyError, ValueError):
            raise ValueError(f"{csv_path}: a row without its variant, controller, scenario and "
                             "training seed") from None
    # The whole table's rows against the config's tasks: cheap, so never sampled.
    wrong = {**{k: f"in episodes.csv {n} times" for k, n in counted.items() if n > 1},
             **{k: "in episodes.csv, not a task of the entry's config" for k in counted
                if k not in tasks},
             **{k: "a task of the entry's config missing from episodes.csv" for k in tasks
                if k not in counted}}
    lines = [f"{_where(k)}: {why}" for k, why in wrong.items()]
    disagreed = [_where(k) for k in wrong]
    seed = secrets.randbelow(2**31) if seed is None else seed
    # Drawn from the sorted keys (episodes.csv's order), so the seed alone names the sample.
    chosen = sample(sorted(k for k in tasks if counted.get(k) == 1), share, seed)
    got = rerun(cfg, [tasks[k] for k in chosen], bounds,
                workers or (1 if len(chosen) < IN_PROCESS else cfg.run.workers))
    wanted = {_where(k) for k in chosen}
    want = [r for r in held if _where(row_key(r)) in wanted]
    deviations = T.compare_episode_rows(got, want, **tolerance_context(cfg))
    beyond = [d for d in deviations if not d.ok]
    disagreed += list(dict.fromkeys(d.where for d in beyond))
    lines += [d.line() for d in beyond]
    record = {"agreed": not disagreed, "share": share, "seed": seed,
              "episodes_rerun": [_where(k) for k in chosen], "episodes_total": len(held),
              "disagreed": disagreed, "cells_beyond_tolerance": len(beyond),
              "cells_within_tolerance": len(deviations) - len(beyond),
              "episodes_sha256": digest, "source": str(source), "source_sha256": entry["source_sha256"],
              "suite_results": str(committed), "pipealign": _version(), **git_state(),
              "command_line": argv or ["verify", str(folder)],
              "at": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
              "wall_s": round(time.monotonic() - started, 2)}
    run["verified"] = record
    atomic_write(folder / "run.json", strict_json(run, indent=1))
    return {**record, "lines": lines}


def _version() -> str | None:
    try:
        return metadata.version("pipealign")
    except metadata.PackageNotFoundError:
        return None


def verified(folder: Path, run: dict | None = None) -> dict | None:
    """The folder's ``verified`` record when it says the sample agreed and the folder's
    ``episodes.csv`` is still the one it checked; else None (never verified, a disagreement,
    or the table edited since)."""
    if run is None:
        try:
            run = json.loads((Path(folder) / "run.json").read_text())
        except (OSError, ValueError):
            return None
    rec = run.get("verified") if isinstance(run, dict) else None
    if not isinstance(rec, dict) or rec.get("agreed") is not True:
        return None
    try:
        return rec if rec.get("episodes_sha256") == _sha256(Path(folder) / "episodes.csv") else None
    except OSError:
        return None


def verify_command(args) -> int:
    """``pipealign verify``: exit 0 when every rerun episode agrees, 1 naming those that do not."""
    rec = verify(args.entry_dir, args.share, args.seed, args.results, args.workers,
                 argv=["pipealign", *getattr(args, "argv", ["verify", args.entry_dir])])
    n, total = len(rec["episodes_rerun"]), rec["episodes_total"]
    for line in rec["lines"][:20]:
        print(line)
    if len(rec["lines"]) > 20:
        print(f"... and {len(rec['lines']) - 20} more")
    share = f"{rec['share']:.0%}".replace("%", " %")
    head = (f"verify {args.entry_dir}: {n} of {total} episodes rerun ({share} sample, "
            f"seed {rec['seed']}) from {rec['source']} in {rec['wall_s']:.1f} s")
    if rec["agreed"]:
        print(f"{head}: every one agrees within the stated tolerances "
              f"({rec['cells_within_tolerance']} cells differ within them); recorded in run.json")
        return 0
    named = ", ".join(rec["disagreed"][:5]) + (" ..." if len(rec["disagreed"]) > 5 else "")
    print(f"{head}: {len(rec['disagreed'])} episode(s) disagree: {named}; recorded in run.json")
    return 1
