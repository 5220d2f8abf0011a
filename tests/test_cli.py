import json
import subprocess
import sys

import pytest

from pipealign.benchmarks.jobs.perf import sensing_benchmark
from pipealign.cli import main
from pipealign.envs.sensing.camera import OcamCamera


def test_render_then_measure_round_trip(tmp_path, capsys):
    frame = tmp_path / "frame.png"
    assert main(["render", "--offset", "-300,-250", "--resolution", "640", "--out", str(frame)]) == 0
    assert frame.is_file()
    capsys.readouterr()
    assert main(["measure", str(frame), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["valid"] and out["reason"] == ""
    assert out["centre_mm"] == pytest.approx([-300, -250], abs=0.5)
    assert out["diameter_mm"] == pytest.approx(1220, abs=1)
    assert set(out) == {"centre_mm", "diameter_mm", "residual_rms_mm", "n_points", "valid", "reason"}


def test_measure_with_a_camera_file(tmp_path, capsys):
    cam = OcamCamera.equidistant(210, 600)
    cam.to_calib_results(tmp_path / "calib_results.txt")
    frame = tmp_path / "f.png"
    main(["render", "--lens", "equidistant-210", "--resolution", "600", "--offset", "50,60",
          "--out", str(frame)])
    capsys.readouterr()
    assert main(["measure", str(frame), "--camera", str(tmp_path / "calib_results.txt"),
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["centre_mm"] == pytest.approx([50, 60], abs=0.5)


def test_measure_reports_an_invalid_frame(tmp_path, capsys):
    import numpy as np

    from pipealign.envs.sensing.imageio import save_image
    save_image(tmp_path / "black.png", np.zeros((640, 640, 3), np.uint8))
    assert main(["measure", str(tmp_path / "black.png"), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["valid"] is False and "not found" in out["reason"]
    assert out["centre_mm"] == [None, None]


@pytest.mark.parametrize("argv, message", [
    (["measure", "/nonexistent/frame.png"], "no such image file"),
    (["render", "--lens", "pinhole", "--out", "x.png"], "--lens"),
    (["render", "--offset", "900,0", "--out", "x.png"], "outside the pipe"),
])
def test_bad_input_gives_one_clear_line(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_not_an_image_file(tmp_path, capsys):
    (tmp_path / "notes.png").write_text("hello")
    assert main(["measure", str(tmp_path / "notes.png")]) == 2
    assert "not a readable image" in capsys.readouterr().err


def test_help_lists_every_verb():
    out = subprocess.run([sys.executable, "-m", "pipealign.cli", "--help"], capture_output=True,
                         text=True, check=True).stdout
    for verb in ("render", "measure", "perf", "accuracy"):
        assert verb in out


def test_perf_figures_have_the_documented_shape():
    result = sensing_benchmark(640, frames=3, repeats=6, render_repeats=1)
    assert {"render", "extract", "reconstruct", "fit", "pipeline"} <= set(result)
    for stage in result.values():
        assert stage["median_ms"] > 0 and stage["p90_ms"] >= stage["median_ms"]


def test_perf_table_puts_each_workload_beside_its_target():
    from pipealign.benchmarks.jobs.perf import env_benchmark, format_table

    fig = {"640x640": {"env_step_image": env_benchmark(640, "fast")},
           "workloads": {"paper_bench": {"wall_s": 71.5, "on": "2 workers"},
                         "ppo_fast_seed": {"wall_s": 118.0, "on": "one process"}}}
    table = format_table(fig)
    assert "target: 640x640 >= 3000/s" in table
    paper = next(line for line in table.splitlines() if line.startswith("paper_bench"))
    assert "71.5 s wall" in paper and "<= 75 s" in paper
    assert "<= 120 s" in next(line for line in table.splitlines() if line.startswith("ppo_fast"))


def test_image_steps_split_into_their_parts():
    from pipealign.benchmarks.jobs.perf import env_benchmark, format_table
    from pipealign.envs.world import raster

    paint = raster.paint_ring
    fig = env_benchmark(320, "image")
    assert raster.paint_ring is paint  # the timers are taken off again
    split = fig["split_ms"]
    assert set(split) == {"band", "tracking", "redraws", "rest"}
    assert all(v > 0 for v in split.values())
    assert abs(sum(split.values()) - 1e3 / fig["steps_per_s"]) < 1e-2
    assert "640x640 env_step_image, ms a step: band" in format_table({"640x640": {"env_step_image": fig}})


def test_a_failing_workload_is_a_clear_error(tmp_path, monkeypatch):
    import pipealign.benchmarks.jobs.perf as perf

    real = perf.subprocess.run
    monkeypatch.setattr(perf.subprocess, "run", lambda argv, **kw: real(
        [*argv[:3], "bench", str(tmp_path / "missing.yaml")], **kw))  # a job that fails
    with pytest.raises(ValueError, match="--long: `pipealign bench .*` failed .*no paper_bench"):
        perf.workload_benchmark(tmp_path)


def test_env_step_figures_cover_whole_episodes():
    from pipealign.benchmarks.jobs.perf import env_benchmark

    fig = env_benchmark(640, "fast")
    assert {"median_ms", "p90_ms", "steps_per_s", "median_steps_per_s"} <= set(fig)
    assert fig["steps_per_s"] > 0 and fig["median_steps_per_s"] > 0
