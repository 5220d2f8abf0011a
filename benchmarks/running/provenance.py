"""Where a result came from: the commit, whether the tree was clean, the command, the versions.

``numerics`` records what the numbers depend on beyond the code and the versions: the BLAS
libraries loaded, their versions and core types (threadpoolctl), the CPU's model and SIMD
flags, torch's CPU capability and BLAS, and the environment variables that steer them. Two runs
that differ there agree within the stated tolerances, not to the bit (``benchmarks/analysis/tolerances.py``);
``pipealign compare`` warns when they differ.

Taken when a run *starts* (``pipealign bench``, ``pipealign train``), so a run's own outputs
cannot make it look dirty. ``git_dirty`` is whether ``git status --porcelain`` lists any change
outside ``results/`` (tracked edits and untracked files), with ``results/models/`` counted: the
shipped models are inputs of the benchmarks. Other results folders are outputs; regenerating one
does not change what the next run computes. Shipped results and models must have
``git_dirty: false`` and a commit in the history (``tests/test_provenance.py``).
"""

from __future__ import annotations

import os
import platform
import re
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

PACKAGES = ("pipealign", "numpy", "scipy", "opencv-python-headless", "numba", "gymnasium", "osqp",
            "control", "torch", "stable-baselines3")


def _git(*args: str) -> str | None:
    try:
        out = subprocess.run(["git", *args], capture_output=True, text=True,
                             cwd=Path(__file__).parent, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def counts_as_dirty(path: str) -> bool:
    """Whether a changed path makes the tree dirty for provenance (see the module's docstring)."""
    return not path.startswith("results/") or path.startswith("results/models/")


def git_state() -> dict:
    """``git_commit`` (None outside a repository), ``git_dirty`` and the first dirty paths."""
    commit = (_git("rev-parse", "HEAD") or "").strip() or None
    status = _git("status", "--porcelain", "--untracked-files=all")
    if commit is None or status is None:
        return {"git_commit": commit, "git_dirty": None, "git_dirty_paths": []}
    paths = []  # both sides of a rename or copy: code moved into results/ is still a change
    for line in status.splitlines():
        if line.strip():
            paths += [p.strip('"') for p in line[3:].split(" -> ")]
    dirty = list(dict.fromkeys(p for p in paths if counts_as_dirty(p)))
    return {"git_commit": commit, "git_dirty": bool(dirty), "git_dirty_paths": dirty[:20]}


_SIMD = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512bw", "avx512vl",
         "avx512_vnni", "avx512_bf16", "amx_tile", "asimd", "sve")
NUMERICS_ENV = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "NPY_DISABLE_CPU_FEATURES",
                "ATEN_CPU_CAPABILITY", "MKL_CBWR", "NUMBA_CPU_NAME")


def _cpu() -> dict:
    model, flags = platform.processor() or platform.machine(), set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and value.strip():
                model = value.strip()
            elif key.strip() in ("flags", "Features"):
                flags = set(value.split())
            if flags and model:
                break
    except OSError:  # not Linux: numpy's own detection
        try:
            from numpy._core._multiarray_umath import __cpu_features__
        except ImportError:  # numpy 1
            from numpy.core._multiarray_umath import __cpu_features__
        flags = {k.lower() for k, on in __cpu_features__.items() if on}
    return {"model": model, "simd": [f for f in _SIMD if f in flags]}


def _torch() -> dict | None:
    try:
        import torch
    except ImportError:
        return None
    blas = re.search(r"BLAS_INFO=(\w+)", torch.__config__.show())
    mkl = re.search(r"Math Kernel Library Version ([\w.]+)", torch.__config__.show())
    return {"cpu_capability": torch.backends.cpu.get_cpu_capability(),
            "blas": blas.group(1) if blas else None, "mkl_version": mkl.group(1) if mkl else None}


#: ``numerics``' torch record for a run none of whose entries runs torch: importing it only to
#: record its kernels took about 2.4 s of a small run; its version is in ``versions`` all the same.
TORCH_NOT_LOADED = "not loaded: no entry of the run uses torch"


def numerics(torch: bool = True) -> dict:
    """The BLAS libraries (numpy's, scipy's, OpenCV's), the CPU, torch's kernels and the steering
    environment variables: what can change a last bit between two machines. ``torch=False``
    (a run of no learned entry) records torch's kernels only if torch is already imported, and
    ``TORCH_NOT_LOADED`` otherwise, without importing it."""
    # Load every BLAS the runs use (numpy's, scipy's, OpenCV's own OpenBLAS), so the record does
    # not depend on what happened to be imported before it was taken.
    import cv2  # noqa: F401
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info

    blas = [{"library": i.get("internal_api"), "file": Path(i.get("filepath", "")).name,
             "version": i.get("version"), "core_type": i.get("architecture")}
            for i in threadpool_info() if i.get("user_api") == "blas"]
    blas.sort(key=lambda b: b["file"])
    kernels = _torch() if torch or "torch" in sys.modules else TORCH_NOT_LOADED
    return {"blas": blas, "cpu": _cpu(), "torch": kernels,
            "env": {k: os.environ[k] for k in NUMERICS_ENV if k in os.environ}}


def numerics_differences(a: dict | None, b: dict | None) -> list[str]:
    """What differs between two runs' ``numerics`` (library file names aside), one line each.
    torch's kernels are compared only when both runs loaded torch: a run that did not cannot
    depend on them."""
    if not a or not b:
        return ["one of them records no numerics (made before run.json recorded them)"]
    def blas(n):
        return sorted((x["library"], x["version"], x["core_type"]) for x in n.get("blas", []))
    out = []
    torch_a, torch_b = a.get("torch"), b.get("torch")
    if TORCH_NOT_LOADED in (torch_a, torch_b):
        torch_a = torch_b = None
    for what, x, y in (("BLAS (library, version, core type)", blas(a), blas(b)),
                       ("CPU", a.get("cpu", {}).get("model"), b.get("cpu", {}).get("model")),
                       ("SIMD flags", a.get("cpu", {}).get("simd"), b.get("cpu", {}).get("simd")),
                       ("torch", torch_a, torch_b),
                       ("environment", a.get("env"), b.get("env"))):
        if x != y:
            out.append(f"{what}: {x} against {y}")
    return out


def uses_torch(cfg) -> bool:
    """Whether an entry of ``cfg`` (a ``BenchConfig``) may run torch: a learned one, or one from
    outside pipealign (its code is not known here). Decides ``provenance``'s ``torch``."""
    from pipealign.controllers import controller_class
    from pipealign.controllers.ppo import LearnedController

    for c in cfg.controllers:
        cls = getattr(controller_class(c.name), "wrapped", controller_class(c.name))
        if not getattr(cls, "__module__", "").startswith("pipealign.") or (
                isinstance(cls, type) and issubclass(cls, LearnedController)):
            return True
    return False


def provenance(argv: list[str], torch: bool = True) -> dict:
    """Commit and tree state, command line, package versions, machine and its numerics
    (``numerics(torch)``: ``uses_torch`` of the run's config says whether torch's kernels count)."""
    def version(pkg):
        try:
            return metadata.version(pkg)
        except metadata.PackageNotFoundError:
            return None
    return {**git_state(), "command_line": argv,
            "versions": {p: version(p) for p in PACKAGES},
            "python": sys.version.split()[0], "machine": platform.platform(),
            "cpus": os.cpu_count(), "numerics": numerics(torch)}


def numerics_warnings(dirs: list[str]) -> list[str]:
    """``pipealign compare``'s warnings: each results folder whose ``run.json`` numerics differ
    from the first folder's (their numbers then agree within tolerances, not to the bit)."""
    import json

    def load(d):
        path = Path(d) / "run.json"
        return json.loads(path.read_text()).get("numerics") if path.is_file() else None

    first, out = load(dirs[0]), []
    for d in dirs[1:]:
        diff = numerics_differences(first, load(d))
        if diff:
            out.append(f"warning: {dirs[0]} and {d} may not share their numerics, so they agree "
                       "within the stated tolerances, not to the bit: " + "; ".join(diff))
    return out


def _proc_stat(pid: str) -> list[str] | None:
    """``/proc/<pid>/stat``'s fields after the command's name (state, ppid, ...); None when
    the process is gone or there is no /proc."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return text[text.rfind(")") + 2:].split()


def _descendants_cpu_s() -> float:
    """User + system seconds of this process's live descendants, each with the children it has
    waited for (``/proc``: 0 where there is none). A pool's workers are its forkserver's
    children, which this process never waits for: ``os.times`` alone would miss them."""
    try:
        pids = [p for p in os.listdir("/proc") if p.isdigit()]
    except OSError:
        return 0.0
    stats = {p: s for p in pids if (s := _proc_stat(p)) is not None}
    children: dict[str, list[str]] = {}
    for pid, s in stats.items():
        children.setdefault(s[1], []).append(pid)
    total, todo = 0.0, list(children.get(str(os.getpid()), []))
    while todo:
        pid = todo.pop()
        s = stats[pid]
        total += sum(int(x) for x in s[11:15])  # utime, stime, cutime, cstime
        todo += children.get(pid, [])
    return total / os.sysconf("SC_CLK_TCK")


def cpu_seconds() -> float:
    """User + system CPU seconds so far of this process, the children it waited for and its
    live descendants (a pool's workers included)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system + _descendants_cpu_s()


def _load_1m() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:  # not available on this system
        return None


def _signature(path: Path) -> tuple:
    """What identifies a stored episode's files (inode, mtime, size; ``store.py``'s suffixes):
    an episode that ran is written anew, under a new inode."""
    out = []
    for suffix in (".npz", ".failed.json"):
        try:
            st = path.with_suffix(suffix).stat()
            out.append((st.st_ino, st.st_mtime_ns, st.st_size))
        except OSError:
            out.append(None)
    return tuple(out)


class RunClock:
    """What a run costs, from its start to :meth:`record`: started on the store files of its
    episodes (``store.episode_path``, without suffix) and the number of workers."""

    def __init__(self, episode_files: list[Path], workers: int):
        self.files, self.workers = list(episode_files), workers
        self.before = [_signature(p) for p in self.files]
        self.load_start = _load_1m()
        self.cpu_start = cpu_seconds()
        self.wall_start = time.perf_counter()

    def record(self) -> dict:
        """``wall_s`` (the run: episodes and report), ``cpu_s`` (user + system of this process
        and its descendants: a remote Ray cluster's is not seen), ``workers``, ``cpu_count``,
        ``load_1m_start`` / ``_end`` (``os.getloadavg``: what else the machine ran), and
        ``episodes_run`` / ``episodes_reused``: a stored episode whose files are unchanged was
        reused, any other ran (its files are written anew)."""
        wall = time.perf_counter() - self.wall_start
        cpu = max(cpu_seconds() - self.cpu_start, 0.0)
        reused = sum(a == b and a != (None, None)
                     for a, b in zip(self.before, map(_signature, self.files), strict=True))
        return {"wall_s": round(wall, 3), "cpu_s": round(cpu, 3), "workers": self.workers,
                "cpu_count": os.cpu_count() or 1, "load_1m_start": self.load_start,
                "load_1m_end": _load_1m(), "episodes_run": len(self.files) - reused,
                "episodes_reused": reused}
