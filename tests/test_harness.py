"""The harness under abuse: a run killed with SIGKILL (main process and workers) loses no
finished episode and leaves no half-written file, and its rerun gives the same tables; a
simulator server that dies mid-run gives failed episodes with their reason while the run goes
on."""

import csv
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from pipealign.cli import main

TINY = """
name: tiny
env: {preset: lunette, resolution: 320, sensing: image, horizon_steps: 300}
scenarios: {kind: random, n: 6, master_seed: 5, radius_mm: 150, step_radius_mm: 60}
controllers:
  - {name: pid_pbvs}
  - {name: mpc}
  - {name: ibvs}
run: {workers: 2, bootstrap_samples: 200, baseline: pid_pbvs}
"""


def _table(path: Path) -> list[list[str]]:
    with open(path) as f:
        rows = list(csv.reader(f))
    keep = [i for i, c in enumerate(rows[0]) if not c.startswith("compute_ms")]
    return [[r[i] for i in keep] for r in rows]


def _bench(cfg: Path, store: Path, out: Path, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "pipealign.cli", "bench", str(cfg), "--store",
                             str(store), "--out", str(out), "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True, **kw)


def test_a_killed_run_loses_nothing_and_resumes_to_the_same_tables(tmp_path):
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY)
    store, out = tmp_path / "store", tmp_path / "out"
    proc = _bench(cfg, store, out)
    deadline = time.time() + 240
    while time.time() < deadline and len(list(store.rglob("*.npz"))) < 3:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the main process and its workers, mid-run
    proc.wait()
    finished = sorted(store.rglob("*.npz"))
    assert 3 <= len(finished) < 18, "the kill should land mid-run"
    for p in finished:  # every episode file that exists is whole
        with np.load(p) as z:
            assert "true_centre_mm" in z.files
    assert not list(store.rglob("*.failed.json"))
    assert main(["bench", str(cfg), "--store", str(store), "--out", str(out), "--no-progress"]) == 0
    assert not [p for p in store.rglob("*") if p.name.endswith(".tmp")]
    clean = tmp_path / "clean"
    assert main(["bench", str(cfg), "--store", str(tmp_path / "store2"), "--out", str(clean),
                 "--no-progress"]) == 0
    for name in ("episodes.csv", "summary.csv", "aggregate.csv"):
        assert _table(out / name) == _table(clean / name), name


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_server_that_dies_mid_run_fails_its_episodes_with_the_reason(tmp_path):
    port = _free_port()
    server = subprocess.Popen([sys.executable, "-m", "pipealign.cli", "serve", "--port", str(port)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              start_new_session=True)
    try:
        deadline, up = time.time() + 60, False
        while time.time() < deadline and not up:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                up = True
            except OSError:
                time.sleep(0.2)
        assert up, "pipealign serve did not come up"
        cfg = tmp_path / "remote.yaml"
        cfg.write_text(f"""
name: remote
env: {{preset: lunette, resolution: 320, horizon_steps: 400, backend: unity,
       unity: {{port: {port}, timeout_s: 5.0}}}}
scenarios: {{kind: random, n: 3, master_seed: 3, radius_mm: 60, step_radius_mm: 30}}
controllers:
  - {{name: pid_pbvs}}
run: {{workers: 1, bootstrap_samples: 200}}
""")
        store, out = tmp_path / "s", tmp_path / "out"
        bench = _bench(cfg, store, out)
        deadline = time.time() + 240
        while time.time() < deadline and not list(store.rglob("*.npz")):
            time.sleep(0.02)
        time.sleep(0.5)  # into the second episode (each takes seconds over the socket)
        os.killpg(server.pid, signal.SIGKILL)
        _, err = bench.communicate(timeout=300)
        assert bench.returncode == 0, err.decode()[-2000:]
    finally:
        if server.poll() is None:
            os.killpg(server.pid, signal.SIGKILL)
    with open(out / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3
    ok = [r for r in rows if r["failed"] == "False"]
    failed = [r for r in rows if r["failed"] == "True"]
    assert ok and failed, rows
    assert all("ConnectionError" in r["failure"] for r in failed), [r["failure"] for r in failed]
