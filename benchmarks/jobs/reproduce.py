"""``pipealign reproduce``: every committed artefact, the command that makes it, and a check.

``results/manifest.yaml`` lists each committed artefact once: its path, the ``pipealign``
command that makes it, its inputs (configs, tuned files, models) and how a regeneration is
compared with it. Three jobs read it:

- ``--list``: each artefact, whether it is *stale* (an input changed after the commit its own
  provenance names, or an artefact it needs is stale) and why, and whether a benchmark's episode
  code changed since (``code_drift.py``: news; ``--check`` is the arbiter);
- ``NAME... --check``: regenerate into a temporary folder from an empty store and compare with
  the committed one under :mod:`.tolerances`, printing what agrees, what differs and by how much;
- ``--stale``: rebuild what is stale in place, in dependency order (a model before the
  benchmarks that use it).

Artefacts whose regeneration cannot be compared cell by cell (a tuning study, a training run:
an ulp changes the path of a search) say so in the manifest (``check: none``, with the reason);
the benchmarks that use them are what is checked.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from functools import lru_cache
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field

from pipealign.benchmarks.analysis import tolerances as T
from pipealign.benchmarks.jobs.code_drift import code_changed
from pipealign.benchmarks.spec.config import VERDICT_FIELDS


@lru_cache(maxsize=1)
def repo_root() -> Path:
    """The checkout whose artefacts these are: the one this package was installed from
    (editable), else the one the working directory is in; ValueError outside any."""
    for where in (Path(__file__).resolve().parents[2], Path.cwd()):
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], capture_output=True,
                             text=True, cwd=where, timeout=30).stdout.strip()
        if top and (Path(top) / "results" / "manifest.yaml").is_file():
            return Path(top)
    raise ValueError("pipealign reproduce works in a git checkout of pipealign (it reads "
                     "results/manifest.yaml and the history); none here or where it is installed")


def default_manifest() -> Path:
    return repo_root() / "results" / "manifest.yaml"


class Artefact(BaseModel):
    model_config = ConfigDict(extra="forbid")

    name: str
    path: str = Field(description="the committed output, a folder or a file, from the repository")
    command: list[str] = Field(description="pipealign's arguments, output options left out")
    inputs: list[str] = Field(description="files and folders the command reads")
    provenance: list[str] = Field(description="the files naming the commit it was made at; none "
                                              "for a page derived from other artefacts only")
    check: Literal["episodes", "calibration", "none"]
    compare: list[str] = Field(default_factory=list, description="calibration: files to compare")
    why_not_checked: str | None = None
    out: Literal["folder", "file", "none"] = Field(
        "folder", description="what --out names: the output folder, a file, or none (the "
                              "command writes in place)")


class Manifest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    artefacts: list[Artefact]

    def named(self, names: list[str]) -> list[Artefact]:
        known = {a.name: a for a in self.artefacts}
        bad = [n for n in names if n not in known]
        if bad:
            raise ValueError(f"unknown artefact {', '.join(bad)}; choose from {', '.join(known)}")
        return [known[n] for n in names]


def load_manifest(path: Path | None = None) -> Manifest:
    path = path or default_manifest()
    try:
        doc = yaml.safe_load(Path(path).read_text())
        return Manifest.model_validate(doc)
    except FileNotFoundError:
        raise ValueError(f"{path}: no manifest") from None
    except Exception as exc:  # pydantic's message names the field
        raise ValueError(f"{path}: {exc}") from exc


# -- staleness ------------------------------------------------------------------------------

def _git(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", *args], capture_output=True, text=True, cwd=repo_root(),
                          timeout=30)


def _glob(pattern: str) -> list[Path]:
    """The files a pattern names, from the repository (or from the root, if absolute)."""
    p = Path(pattern)
    if p.is_absolute():
        return sorted(Path(p.anchor).glob(str(p.relative_to(p.anchor))))
    return sorted(repo_root().glob(pattern))


def _provenances(art: Artefact) -> list[dict]:
    """The provenance records of an artefact's files (one per file, e.g. one per seed): each the
    first record naming a commit."""
    out = []
    for pattern in art.provenance:
        for path in _glob(pattern):
            text = path.read_text()
            doc = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
            out += _records_with_commit(doc)[:1]
    return out


def _records_with_commit(doc) -> list[dict]:
    if isinstance(doc, dict):
        own = [doc] if isinstance(doc.get("git_commit"), str) else []
        return own + [r for v in doc.values() if isinstance(v, dict | list)
                      for r in _records_with_commit(v)]
    if isinstance(doc, list):
        return [r for v in doc for r in _records_with_commit(v)]
    return []


def made_at(art: Artefact) -> list[str]:
    """The commits an artefact's provenance files name."""
    return [r["git_commit"] for r in _provenances(art)]


UNKNOWN = "unknown: "  # a reason that says staleness cannot be told (never rebuilt for it)


def changed_inputs(art: Artefact) -> tuple[list[str], str]:
    """(inputs changed since the artefact was made, or why it is stale or cannot be told)."""
    if not art.provenance:  # derived from other artefacts: as current as they are
        return [], ""
    records = _provenances(art)
    if not records:
        return [], UNKNOWN + "no provenance"
    if any(r.get("git_dirty") for r in records):
        return [], "made from a dirty tree: " + ", ".join(
            list(dict.fromkeys(p for r in records for p in r.get("git_dirty_paths", [])))[:3])
    if not art.inputs:  # it reads nothing but code
        return [], ""
    changed: list[str] = []
    for commit in dict.fromkeys(r["git_commit"] for r in records):
        res = _git("diff", "--name-only", commit, "--", *art.inputs)
        if res.returncode != 0:
            return [], UNKNOWN + f"commit {commit[:8]} is not in this history (a shallow clone?)"
        ignore = _PROSE | (_NOT_TUNING if art.command[0] == "tune" else set())
        own = art.command[1] if len(art.command) > 1 else None
        replaced = _replaced_keys(own)
        changed += [p for p in res.stdout.split() if not _same_yaml(
            commit, p, ignore, set() if p == own else replaced | _replaced_by_includers(p, art.inputs))]
        untracked = _git("ls-files", "--others", "--exclude-standard", "--", *art.inputs)
        changed += untracked.stdout.split()
    return list(dict.fromkeys(changed)), ""


# A task's words for the reader and what only its verdicts read: no episode or tuning reads them.
_PROSE = set(VERDICT_FIELDS)
# How a benchmark's results are written (which trajectories, which tables): a tuning study,
# which writes neither, does not read them.
_NOT_TUNING = {"trajectories", "report"}


def _content(doc, ignore: set[str]):
    if isinstance(doc, dict):
        return {k: _content(v, ignore) for k, v in doc.items() if k not in ignore}
    return [_content(v, ignore) for v in doc] if isinstance(doc, list) else doc


def _replaced_keys(config: str | None) -> set[str]:
    """The top-level keys an artefact's own config sets to a list or a value: those of the
    files it includes are replaced (a mapping merges, so it is still read), so a change there
    changes nothing it reads (the suite's entries, say, for a config that names its own)."""
    doc = _config_doc(config)
    return {k for k, v in doc.items() if k != "include" and not isinstance(v, dict)}


def _config_doc(config: str | None) -> dict:
    """A repository YAML config's top-level mapping; empty when it is none, unreadable or not one."""
    if not config or not config.endswith((".yaml", ".yml")) or not (repo_root() / config).is_file():
        return {}
    try:
        doc = yaml.safe_load((repo_root() / config).read_text())
    except yaml.YAMLError:
        return {}
    return doc if isinstance(doc, dict) else {}


def _replaced_by_includers(path: str, inputs: list[str]) -> set[str]:
    """The top-level keys of ``path`` that every input including it replaces: a training
    config's learning curve reads ``tune_suite.yaml``, which names its own controllers, so the
    suite's entries it includes are not read."""
    target = (repo_root() / path).resolve()
    includers = [_replaced_keys(q) for q in inputs
                 if any((repo_root() / q).parent.joinpath(str(i)).resolve() == target
                        for i in _config_doc(q).get("include") or [])]
    return set.intersection(*includers) if includers else set()


def _same_yaml(commit: str, path: str, ignore: set[str] = _PROSE, top: set[str] = frozenset()) -> bool:
    """Whether a YAML file says the same as at ``commit``, comments, layout, the keys in
    ``ignore`` and the top-level keys in ``top`` aside."""
    if not path.endswith((".yaml", ".yml")) or not (repo_root() / path).is_file():
        return False
    then = _git("show", f"{commit}:{path}")
    try:
        old, new = yaml.safe_load(then.stdout), yaml.safe_load((repo_root() / path).read_text())
        if "/tuned/" in path and isinstance(old, dict) and isinstance(new, dict):
            # A benchmark reads a tuned file's controller and params; its study is provenance.
            old, new = ({k: d.get(k) for k in ("controller", "params")} for d in (old, new))
        if top and isinstance(old, dict) and isinstance(new, dict):
            old, new = ({k: v for k, v in d.items() if k not in top} for d in (old, new))
        return then.returncode == 0 and _content(old, ignore) == _content(new, ignore)
    except yaml.YAMLError:
        return False


def needs(art: Artefact, manifest: Manifest) -> list[str]:
    """The artefacts whose output is among this one's inputs."""
    def inside(inp: str, out: str) -> bool:
        return inp == out or inp.startswith(out.rstrip("/") + "/") or out.startswith(inp.rstrip("/") + "/")
    return [o.name for o in manifest.artefacts
            if o.name != art.name and any(inside(i, o.path) for i in art.inputs)]


def staleness(manifest: Manifest) -> dict[str, str]:
    """Per artefact: "" when current, else why it is stale (or cannot be told)."""
    own = {}
    for art in manifest.artefacts:
        changed, why = changed_inputs(art)
        own[art.name] = why or (f"changed: {', '.join(changed[:3])}"
                                + (f" and {len(changed) - 3} more" if len(changed) > 3 else "")
                                if changed else "")
    out = dict(own)
    for art in order(manifest, [a.name for a in manifest.artefacts]):
        late = [n for n in needs(art, manifest) if out.get(n) and not out[n].startswith(UNKNOWN)]
        if late and not out[art.name]:
            out[art.name] = f"needs stale {', '.join(late)}"
    return out


def with_needs(manifest: Manifest, names: list[str]) -> list[str]:
    """``names`` and, transitively, every artefact they read."""
    out: list[str] = []
    todo = list(names)
    while todo:
        n = todo.pop()
        if n not in out:
            out.append(n)
            todo += needs(manifest.named([n])[0], manifest)
    return out


def order(manifest: Manifest, names: list[str]) -> list[Artefact]:
    """``names`` in dependency order (what an artefact needs first); a cycle is an error."""
    done: list[str] = []
    visiting: set[str] = set()

    def visit(name: str) -> None:
        if name in done:
            return
        if name in visiting:
            raise ValueError(f"manifest: dependency cycle through {name}")
        visiting.add(name)
        for dep in needs(manifest.named([name])[0], manifest):
            visit(dep)
        visiting.discard(name)
        done.append(name)

    for n in names:
        visit(n)
    wanted = set(names)
    return manifest.named([n for n in done if n in wanted])


# -- regeneration ---------------------------------------------------------------------------

def command_line(art: Artefact, out: Path, store: Path | None) -> list[str]:
    """The artefact's command with its output (and, for benchmarks, an empty store) redirected."""
    if art.out == "none":
        return list(art.command)
    target = out if art.out == "folder" else out / Path(art.path).name
    cmd = [*art.command, "--out", str(target)]
    if store is not None and art.command[0] in ("bench", "tune"):
        cmd += ["--store", str(store), "--no-progress"]
    if art.command[0] == "train":
        cmd += ["--no-progress"]
    return cmd


def run_pipealign(args: list[str]) -> None:
    """``pipealign ARGS`` in a fresh process (its own pools, its own BLAS state), from the
    repository, so the configs' relative paths resolve as in the manifest (``-P``: the
    checkout's own ``pipealign/`` folder must not shadow an installed package)."""
    safe_path = ["-P"] if sys.version_info >= (3, 11) else []
    res = subprocess.run([sys.executable, *safe_path, "-m", "pipealign.cli", *args], cwd=repo_root())
    if res.returncode != 0:
        raise RuntimeError(f"pipealign {' '.join(args)} exited {res.returncode}")


def _read_csv(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def _records(path: Path) -> list[dict]:
    if path.suffix == ".csv":
        return _read_csv(path)
    doc = json.loads(path.read_text())
    if isinstance(doc, dict):  # {"provenance": ..., "tables"|"rows": [...]}
        doc = next(v for k, v in doc.items() if k != "provenance")
    return doc


def bench_tolerance_context(config_path: Path) -> dict:
    """What :func:`tolerances.compare_episode_rows` needs of a benchmark config: the control
    period per variant, per (variant, scenario) the last settling time each segment allows, and
    the variants scored on tracking (as keyword arguments)."""
    from pipealign.benchmarks.spec.config import load_bench_config
    from pipealign.benchmarks.spec.scenarios import variant_scenarios, variants

    cfg = load_bench_config(config_path)
    periods, bounds = {}, {}
    for var in variants(cfg):
        _, dt, steps, _ = cfg.variant_env(var).plant()
        periods[var.label], horizon = dt, dt * steps
        for sc in variant_scenarios(cfg, var):
            starts = list(sc.segment_starts_s(horizon))
            ends = [*starts[1:], horizon]
            bounds[(var.label, sc.id)] = [e - s - cfg.metrics.dwell_s
                                          for s, e in zip(starts, ends, strict=True)]
    return {"period_s": periods, "boundaries_s": bounds,
            "tracking_variants": {v.label for v in variants(cfg) if v.score == "tracking"}}


def compare(art: Artefact, regenerated: Path) -> list[T.Deviation]:
    """The regenerated output against the committed one."""
    committed = repo_root() / art.path
    if art.check == "episodes":
        return T.compare_episode_rows(_read_csv(regenerated / "episodes.csv"),
                                      _read_csv(committed / "episodes.csv"),
                                      **bench_tolerance_context(repo_root() / art.command[1]))
    if art.check == "calibration":
        out = []
        for name in art.compare:
            got, want = _records(regenerated / name), _records(committed / name)
            if len(got) != len(want):
                out.append(T.Deviation(name, "(records)", len(got), len(want), "exact", False))
            for i, (g, w) in enumerate(zip(got, want, strict=False)):
                out += T.compare_calibration(g, w, f"{name}[{i}]")
        return out
    return []


def check(art: Artefact, keep: Path | None = None) -> tuple[list[T.Deviation], float]:
    """Regenerate ``art`` from an empty store into a temporary folder (or ``keep``) and compare;
    (deviations, wall seconds)."""
    if art.check == "none":
        return [], 0.0
    with tempfile.TemporaryDirectory(prefix=f"reproduce-{art.name}-") as tmp:
        work = Path(keep).resolve() if keep else Path(tmp)
        for old in (work / "out", work / "store"):  # from an empty store, into an empty folder
            shutil.rmtree(old, ignore_errors=True)
        out = work / "out"
        out.mkdir(parents=True)
        t0 = time.perf_counter()
        run_pipealign(command_line(art, out, work / "store"))
        wall = time.perf_counter() - t0
        return compare(art, out), wall


def rebuild(art: Artefact) -> None:
    """Regenerate ``art`` in place (its committed path)."""
    target = repo_root() / art.path
    out = target if art.out == "folder" else target.parent
    with tempfile.TemporaryDirectory(prefix=f"reproduce-{art.name}-store-") as store:
        run_pipealign(command_line(art, out, Path(store)))  # an empty store: nothing reused


# -- the verb -------------------------------------------------------------------------------

def command(args) -> int:
    manifest = load_manifest(Path(args.manifest) if args.manifest else None)
    names = args.names or [a.name for a in manifest.artefacts]
    arts = order(manifest, names) if args.names else manifest.artefacts
    if sum([args.list, args.check, args.stale]) != 1:
        raise ValueError("say one of --list, --check or --stale")
    if args.list:
        stale = staleness(manifest)
        width = max(len(a.name) for a in arts)
        print(f"{'artefact':<{width}}  {'inputs':<40}  {'check':<12}  {'episode code':<40}  command")
        for a in arts:
            state = f"stale ({stale[a.name]})" if stale[a.name] else "current"
            checked = a.check if a.check != "none" else "not compared"
            code = code_changed(a.command[1], made_at(a), repo_root()) if a.command[0] == "bench" else "-"
            print(f"{a.name:<{width}}  {state:<40}  {checked:<12}  {code:<40}  pipealign", *a.command)
        return 0
    if args.stale:
        return rebuild_stale(manifest, names if args.names else None)
    failed = 0
    rows = []
    for a in arts:
        if a.check == "none":
            rows.append((a.name, "not compared", a.why_not_checked or "", ""))
            continue
        print(f"regenerating {a.name}: pipealign {' '.join(a.command)}", flush=True)
        devs, wall = check(a, Path(args.keep) / a.name if args.keep else None)
        bad = [d for d in devs if not d.ok]
        failed += bool(bad)
        worst = T.max_deviations(devs)
        largest = sorted(worst.items(), key=lambda kv: -_rank(kv[1]))[:4]
        summary = ", ".join(f"{c} {v:.3g}" for c, v in largest)
        rows.append((a.name, "DIFFERS" if bad else "agrees",
                     f"{len(devs) - len(bad)} cells within tolerance, {len(bad)} beyond",
                     f"{wall:.0f} s" + (f"; largest: {summary}" if summary else "")))
        if bad:
            print(T.format_deviations(devs))
    print("\n| artefact | verdict | cells | wall time, largest deviations |\n|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")
    return 1 if failed else 0


def rebuild_stale(manifest: Manifest, names: list[str] | None) -> int:
    """Rebuild, in dependency order, the stale artefacts (of ``names`` and what they read) whose
    inputs are all current. An artefact that reads a stale one waits: it must be made from the
    rebuilt one once that is committed (results come from a clean tree), so it is named for the
    next round. Refuses a dirty tree, whose outputs could not say where they came from."""
    from pipealign.benchmarks.running.provenance import git_state

    state = git_state()
    if state["git_dirty"]:
        raise ValueError("--stale rebuilds from a clean tree (its outputs record the commit): "
                         f"commit or stash {', '.join(state['git_dirty_paths'][:5])} first")
    stale = staleness(manifest)
    wanted = with_needs(manifest, names) if names else [a.name for a in manifest.artefacts]
    todo = [a for a in order(manifest, wanted) if stale[a.name]]
    unknown = [a for a in todo if stale[a.name].startswith(UNKNOWN)]
    ready = [a for a in todo if a not in unknown and not stale[a.name].startswith("needs stale")]
    waiting = [a for a in todo if stale[a.name].startswith("needs stale")]
    if not todo:
        print("nothing is stale")
    for a in ready:
        print(f"rebuilding {a.name} ({stale[a.name]}): pipealign {' '.join(a.command)}", flush=True)
        rebuild(a)
    for a in unknown:
        print(f"not rebuilt: {a.name} ({stale[a.name][len(UNKNOWN):]})")
    if waiting:
        print("commit what was rebuilt, then run --stale again for: "
              + ", ".join(f"{a.name} ({stale[a.name]})" for a in waiting))
    return 0


def _rank(v: float) -> float:
    return math.inf if not math.isfinite(v) else v


def bench_inputs(config_path: Path) -> list[str]:
    """What a benchmark config reads: its file, includes, tuned files and played seed folders."""
    from pipealign.benchmarks.spec.config import load_bench_config
    from pipealign.controllers import controller_class
    from pipealign.controllers.ppo import LearnedController

    root = repo_root()
    config_path = Path(config_path).resolve()
    files, todo = [], [config_path]
    while todo:
        path = todo.pop()
        if path in files:
            continue
        files.append(path)
        doc = yaml.safe_load(path.read_text()) or {}
        todo += [(path.parent / inc).resolve() for inc in doc.get("include", []) or []]
    cfg = load_bench_config(config_path)
    out = [str(p.relative_to(root)) for p in files]
    for c in cfg.controllers:
        if c.tuned_from:
            out.append(str((config_path.parent / c.tuned_from).resolve().relative_to(root)))
        kind = controller_class(c.name)
        if isinstance(kind, type) and issubclass(kind, LearnedController):  # a later seed: unread
            out += [str(Path(kind.models_dir_of(c.config)) / f.name)
                    for f in kind.seed_folders(c.config, c.training_seeds).values()]
    if cfg.fig7 is not None:  # its report compares the run with the digitized figure
        out.append("docs/fig7_digitized.csv")
    return list(dict.fromkeys(out))
