"""A hostile user's inputs and a hostile world's faults (issue 38): each gets one line on stderr
naming the field, the file or the address, and the exit status says which kind it was (2 bad
input, 1 the world failed, 130 interrupted); never a traceback. The configs are fuzzed with
Hypothesis: a mutated config loads or is refused with a ValueError naming a field."""

from __future__ import annotations

import errno
import io
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import zlib
from argparse import Namespace
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipealign.benchmarks.spec.config import MAX_SCENARIOS, BenchConfig, load_bench_config
from pipealign.cli import errors, main
from pipealign.envs import files
from pipealign.envs.config import load_env_config
from pipealign.envs.sensing.imageio import MAX_PIXELS, image_size, load_image

ROOT = Path(__file__).resolve().parents[1]
QUICK = str(ROOT / "configs" / "quick.yaml")
#: The smallest bench that runs: one scenario, one controller, 20 steps, in this process.
TINY = ["--set", "scenarios.n=1", "--set", "env.horizon_steps=20", "--set",
        "controllers=[{name: pid_pbvs}]", "--workers", "1", "--no-progress"]


def run_cli(capsys, *argv) -> tuple[int, str]:
    """``pipealign ARGV`` in this process: its exit status and its stderr."""
    try:
        status = main(list(argv))
    except SystemExit as exc:  # argparse's usage errors
        status = exc.code
    return status, capsys.readouterr().err


def one_line(err: str, *names: str) -> str:
    """``err`` is one line naming each of ``names``, with no traceback."""
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for name in names:
        assert name in lines[0], (name, err)
    return lines[0]


def png_header(path: Path, width: int, height: int) -> Path:
    """A PNG whose header states ``width`` x ``height`` RGB and whose pixels are a few rows:
    what an attacker sends (a real 30000 x 30000 one compresses to 2.6 MB); refused from the
    header, it is never decoded."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    idat = zlib.compress(b"\0" * (3 * width + 1) * 4)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat)
                     + chunk(b"IEND", b""))
    return path


@pytest.fixture(scope="module")
def target_image(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("target") / "target.png"
    assert main(["render", "--target", "--resolution", "640", "--out", str(path)]) == 0
    return path


# --- images: a pixel limit read from the header, before decoding ---------------------------

@pytest.mark.parametrize("verb", ["calibrate", "measure"])
def test_an_image_of_900_megapixels_is_refused_from_its_header(verb, tmp_path, capsys):
    big = png_header(tmp_path / "big.png", 30000, 30000)
    extra = ["--out", str(tmp_path / "c.json")] if verb == "calibrate" else []
    status, err = run_cli(capsys, verb, str(big), *extra)
    assert status == 2
    one_line(err, str(big), "megapixels", "scale it down")
    assert not (tmp_path / "c.json").exists()


def test_an_image_just_over_the_limit_is_refused_with_its_size(tmp_path):
    side = int(MAX_PIXELS ** 0.5) + 1  # Pillow's own limit lies above ours: our message
    with pytest.raises(ValueError, match=f"{side} x {side} px is more than the 100 megapixels"):
        load_image(png_header(tmp_path / "over.png", side, side))


def test_an_image_under_the_limit_is_read(target_image):
    assert image_size(target_image) == (640, 640)
    assert load_image(target_image).shape == (640, 640, 3)


@pytest.mark.parametrize("content", [b"", b"not an image at all", b"\x89PNG\r\n\x1a\n\0\0"])
def test_a_file_that_is_no_image_is_named(content, tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_bytes(content)
    with pytest.raises(ValueError, match="bad.png: not a readable image"):
        load_image(bad)


# --- finite numbers: inf and nan refused at validation, with the field's name ------------------

@pytest.mark.parametrize("field", [
    "scenarios.radius_mm", "scenarios.step_radius_mm", "env.pipe_diameter_mm",
    "env.laser_distance_mm", "env.render.noise_sigma", "env.reward.error_scale_mm",
    "env.lunette.tau_s", "env.lunette.speed_limit_mm_s", "env.unity.timeout_s", "env.dt_s",
    "metrics.band_mm", "metrics.dwell_s", "controllers.0.config.kp",
])
@pytest.mark.parametrize("value", [".inf", "-.inf", ".nan"])
def test_a_non_finite_number_is_refused_naming_its_field(field, value, capsys):
    status, err = run_cli(capsys, "bench", QUICK, "--dry-run", "--set", f"{field}={value}")
    assert status == 2
    one_line(err, field, "finite")


def test_a_faults_duration_may_not_be_written_infinite():
    """A fault's duration is infinite by default (forever): written, it is refused as a typo."""
    doc = ["variants=[{label: v, faults: [{kind: dropped_frames, start_s: 1, duration_s: .inf}]}]"]
    with pytest.raises(ValueError, match=r"variants\.0\.faults\.0\.duration_s: inf is not a finite"):
        load_bench_config(QUICK, doc)


def test_an_env_config_file_with_inf_names_the_file_and_field(tmp_path):
    path = tmp_path / "env.yaml"
    path.write_text("pipe_diameter_mm: .inf\n")
    with pytest.raises(ValueError, match=r"env.yaml: pipe_diameter_mm: inf is not a finite"):
        load_env_config(path)
    with pytest.raises(ValueError, match="pipe_diameter_mm: Input should be a finite number"):
        load_env_config({"pipe_diameter_mm": float("nan")})
    path.write_text("- a list\n")
    with pytest.raises(ValueError, match="env.yaml: an env config is a mapping"):
        load_env_config(path)


def test_the_committed_configs_still_validate():
    """The limits and the refusal of inf and nan leave every committed benchmark config valid."""
    from pipealign.benchmarks.spec.train_config import TrainConfig, load_train_config

    training = set(TrainConfig.model_fields) - set(BenchConfig.model_fields)

    def keys(path: Path) -> set[str]:  # its own and its includes' (a recipe may only include)
        doc = yaml.safe_load(path.read_text()) or {}
        return set(doc).union(*(keys(path.parent / i) for i in doc.get("include") or []))

    for path in sorted((ROOT / "configs").glob("*.yaml")):
        (load_train_config if training & keys(path) else load_bench_config)(path)


@pytest.mark.parametrize("field", ["pipe_diameter_mm", "random_radius_mm", "wall_margin_mm"])
def test_an_env_config_given_as_a_mapping_refuses_inf(field):
    """gym.make's keywords and a dict reach the models directly: their own rule refuses it."""
    with pytest.raises(ValueError, match=f"{field}: Input should be a finite number"):
        load_env_config({field: float("inf")})
    with pytest.raises(ValueError, match="lunette.speed_limit_mm_s: Input should be a finite"):
        load_env_config({"lunette": {"speed_limit_mm_s": float("inf")}})


# --- counts: a stated maximum ------------------------------------------------------------

@pytest.mark.parametrize("setting, field", [
    (f"scenarios.n={MAX_SCENARIOS + 1}", "scenarios.n"), ("scenarios.n=1000000000", "scenarios.n"),
    ("scenarios.n=1e9", "scenarios.n"), ("scenarios.noisy_runs=100000", "scenarios.noisy_runs"),
    ("env.horizon_steps=100000000", "env.horizon_steps"), ("env.resolution=30000", "env.resolution"),
    ("run.bootstrap_samples=1000000000", "run.bootstrap_samples"), ("run.workers=0", "run.workers"),
    ("run.workers=1000", "run.workers"), ("controllers.0.training_seeds=[1, 1]", "controllers.0"),
])
def test_an_absurd_count_is_refused_naming_its_field(setting, field, capsys):
    status, err = run_cli(capsys, "bench", QUICK, "--dry-run", "--set", setting)
    assert status == 2
    one_line(err, field)


def test_the_largest_scenario_count_is_accepted():
    cfg = load_bench_config(QUICK, [f"scenarios.n={MAX_SCENARIOS}"])
    assert cfg.scenarios.n == MAX_SCENARIOS


@pytest.mark.parametrize("verb", [["bench", QUICK, "--dry-run"], ["report", "x"]])
@pytest.mark.parametrize("workers", ["0", "-1", "65", "two", "1.5"])
def test_workers_outside_1_to_64_is_a_usage_error(verb, workers, capsys):
    status, err = run_cli(capsys, *verb, "--workers", workers)
    assert status == 2
    assert "argument --workers" in err.splitlines()[-1] and "Traceback" not in err


def test_a_render_of_a_huge_side_is_a_usage_error(tmp_path, capsys):
    status, err = run_cli(capsys, "render", "--resolution", "100000", "--out", str(tmp_path / "a.png"))
    assert status == 2 and "--resolution" in err.splitlines()[-1]


# --- the world's faults: one line, exit 1 --------------------------------------------------

@pytest.mark.parametrize("out", ["afile/x.json", "nowhere/x.json", "."])
def test_calibrate_refuses_an_output_it_cannot_write_before_calibrating(out, tmp_path, target_image,
                                                                        capsys, monkeypatch):
    (tmp_path / "afile").write_text("a file where a folder is meant")
    monkeypatch.chdir(tmp_path)
    status, err = run_cli(capsys, "calibrate", str(target_image), "--out", out)
    assert status == 2
    assert "argument --out" in err.splitlines()[-1] and "Traceback" not in err


def _failing_open(code: int):
    """``open`` for ``envs/files.py``: the file is created, every write to it fails with
    ``code`` (a full disk, a read-only or forbidden folder)."""
    class Full(io.RawIOBase):
        def __init__(self, path):
            self.real = open(path, "wb")  # noqa: SIM115 - closed with this file

        def writable(self):
            return True

        def write(self, data):
            raise OSError(code, os.strerror(code))

        def close(self):
            self.real.close()
            super().close()
    return lambda path, mode="r", *a, **k: Full(path) if "w" in mode else open(path, mode, *a, **k)


@pytest.mark.parametrize("code, fix", [(errno.ENOSPC, "free space"), (errno.EROFS, "read-only"),
                                       (errno.EACCES, "may write")])
def test_a_full_disk_or_a_refused_write_names_the_path(code, fix, tmp_path, target_image, capsys,
                                                       monkeypatch):
    monkeypatch.setattr(files, "open", _failing_open(code), raising=False)
    out = tmp_path / "calib.json"
    status, err = run_cli(capsys, "calibrate", str(target_image), "--out", str(out))
    assert status == 1
    one_line(err, str(out), errno.errorcode[code], fix)
    assert not list(tmp_path.iterdir())  # the half-written temporary file is removed


def test_a_full_disk_during_a_bench_names_the_store_and_resumes(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(files, "open", _failing_open(errno.ENOSPC), raising=False)
    store = tmp_path / "store"
    status, err = run_cli(capsys, "bench", QUICK, *TINY, "--store", str(store),
                          "--out", str(tmp_path / "out"))
    assert status == 1
    one_line(err, str(store), "ENOSPC", "rerun the same command to resume")


def _runner_raising(exc, store_one: bool = False):
    """A stand-in for the runner: stores the first episode as failed (when ``store_one``), then
    raises ``exc``: what a Ctrl-C or a dead worker does mid-run."""
    from pipealign.benchmarks.running import runner
    from pipealign.benchmarks.running.store import episode_path, store_episode

    def run(cfg, out, *args, **kwargs):
        if store_one:
            store_episode(episode_path(Path(out), cfg.config_hash, runner.tasks(cfg)[0].key),
                          {"ok": False, "traceback": "stopped"})
        raise exc
    return run


def test_ctrl_c_during_a_bench_says_what_is_stored_and_how_to_resume(tmp_path, capsys, monkeypatch):
    from pipealign.benchmarks.running import runner

    monkeypatch.setattr(runner, "run", _runner_raising(KeyboardInterrupt, store_one=True))
    store = tmp_path / "store"
    status, err = run_cli(capsys, "bench", QUICK, *TINY, "--store", str(store),
                          "--out", str(tmp_path / "out"))
    assert status == 130
    line = one_line(err, str(store))
    assert line.endswith(f"interrupted: 1 episodes are stored in {store}; rerun the same command "
                         "to resume")


def test_a_dead_worker_is_one_line_and_exit_1(tmp_path, capsys, monkeypatch):
    from pipealign.benchmarks.running import runner

    monkeypatch.setattr(runner, "run", _runner_raising(RuntimeError(
        "a benchmark worker died (killed, or out of memory); the finished episodes are stored: "
        "rerun to resume")))
    status, err = run_cli(capsys, "bench", QUICK, *TINY, "--store", str(tmp_path / "s"),
                          "--out", str(tmp_path / "out"))
    assert status == 1
    one_line(err, "a benchmark worker died", "rerun to resume")


def test_out_of_memory_is_one_line_and_exit_1(tmp_path, capsys, monkeypatch):
    from pipealign.benchmarks.running import runner

    monkeypatch.setattr(runner, "run", _runner_raising(MemoryError()))
    status, err = run_cli(capsys, "bench", QUICK, *TINY, "--store", str(tmp_path / "s"),
                          "--out", str(tmp_path / "out"))
    assert status == 1
    one_line(err, "out of memory", "fewer workers")


def test_pipealign_debug_shows_the_traceback_above_the_line(tmp_path, capsys, monkeypatch):
    from pipealign.benchmarks.running import runner

    monkeypatch.setattr(runner, "run", _runner_raising(RuntimeError("boom")))
    monkeypatch.setenv("PIPEALIGN_DEBUG", "1")
    status, err = run_cli(capsys, "bench", QUICK, *TINY, "--store", str(tmp_path / "s"),
                          "--out", str(tmp_path / "out"))
    assert status == 1
    assert "Traceback" in err and err.strip().splitlines()[-1] == "pipealign bench: error: boom"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_replay_with_no_server_names_the_address_and_serve(tmp_path, capsys):
    record = tmp_path / "session.jsonl"
    record.write_text('{"t": 0, "client": 0, "op": 2, "values": []}\n')
    port = _free_port()
    status, err = run_cli(capsys, "replay", str(record), "--port", str(port))
    assert status == 1
    one_line(err, f"127.0.0.1:{port}", "Connection refused", "pipealign serve")


def test_a_bare_refused_connection_names_the_verbs_address():
    args = Namespace(verb="replay", host="10.0.0.7", port=55001)
    line = errors.connection(args, ConnectionRefusedError(errno.ECONNREFUSED, "Connection refused"))
    assert line == "cannot connect to 10.0.0.7:55001 (connection refused): start pipealign serve first"


@pytest.mark.slow
def test_a_real_ctrl_c_stops_a_running_bench_with_one_line(tmp_path):
    """SIGINT to the whole process group, as a terminal sends it: the workers stop too, and
    only the parent speaks."""
    store = tmp_path / "store"
    argv = [sys.executable, "-m", "pipealign.cli", "bench", QUICK, "--set", "scenarios.n=20",
            "--store", str(store), "--out", str(tmp_path / "out"), "--no-progress"]
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True, cwd=ROOT)
    for _ in range(600):  # until the first episode is stored (or the run ended)
        if p.poll() is not None or any(store.rglob("*.npz")):
            break
        subprocess.run(["sleep", "0.1"])
    os.killpg(p.pid, signal.SIGINT)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    one_line(err, "interrupted:", str(store), "rerun the same command to resume")


# --- the configs fuzzed ------------------------------------------------------------------

def _leaf_keys(doc, prefix=""):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _leaf_keys(v, f"{prefix}{k}.")
    elif isinstance(doc, list) and doc:
        for i, v in enumerate(doc):
            yield from _leaf_keys(v, f"{prefix}{i}.")
    yield prefix.rstrip(".")


FIELDS = {*BenchConfig.model_fields, "--set", "keep_variants", "include"}
KEYS = sorted({k for k in _leaf_keys(load_bench_config(QUICK).record()) if k}
              | {"include", "keep_variants", "variants.0", "unknown_key", "env.unknown"})
VALUES = [".inf", "-.inf", ".nan", "1e308", "1e309", "-1", "0", "1000000000000", "'..'",
          "'../../etc/passwd'", "/abs/path", "null", "[]", "{}", "true", "abc", "1.5", "-0.0",
          "[1, 2]", "{a: 1}", "'x' ", "'\\0'"]


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(KEYS), st.sampled_from(VALUES)), min_size=1, max_size=3))
def test_a_mutated_config_loads_or_is_refused_naming_a_field(mutations):
    overrides = [f"{key}={value}" for key, value in mutations]
    try:
        cfg = load_bench_config(QUICK, overrides)
    except ValueError as exc:  # each line names a field of the schema (or the --set)
        lines = str(exc).removeprefix(f"{QUICK}: ").removeprefix("invalid config:\n").splitlines()
        assert lines, overrides
        for line in lines:
            named = re.match(r"\s*(?:(--set) |([a-z_]+)[.:])", line)
            assert named, (overrides, str(exc))
            assert (named[1] or named[2]) in FIELDS | {k.split(".")[0] for k, _ in mutations}, (
                overrides, str(exc))
        return
    assert isinstance(cfg, BenchConfig)
    assert len(cfg.config_hash) == 16



def test_a_set_into_an_index_past_a_lists_end_is_one_line():
    """``--set controllers=[] --set controllers.0.config=...`` names the index (it raised an
    IndexError traceback: hypothesis found it)."""
    from pipealign.benchmarks.spec.loading import apply_set

    doc = apply_set({"controllers": [{"name": "pid_pbvs"}]}, "controllers=[]")
    with pytest.raises(ValueError, match=r"controllers\.0 is not an index of a list of 0"):
        apply_set(doc, "controllers.0.config=.inf")
