"""The seed's simulator protocol: ``pipealign serve`` and the ``unity`` backend, over real sockets."""

import json
import logging
import math
import socket
import struct
import threading
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipealign.envs.config import load_env_config
from pipealign.envs.pipe_align_env import PipeAlignEnv
from pipealign.envs.seed_protocol import (
    CommandParser,
    SeedClient,
    SeedServer,
    SeedSimulator,
    pack,
    replay,
)


def serve(**kw):
    sim_kw = {k: kw.pop(k) for k in ("laser_style", "frame_time_s") if k in kw}
    srv = SeedServer(SeedSimulator(**sim_kw), port=0, **kw)
    srv.start()
    return srv


@pytest.fixture
def server():
    srv = serve()
    yield srv
    srv.shutdown()
    srv.server_close()


def connect(srv) -> socket.socket:
    s = socket.create_connection(srv.server_address[:2], timeout=10)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s


def recv_exactly(s, n):
    buf = b""
    while len(buf) < n:
        chunk = s.recv(n - len(buf))
        assert chunk, f"connection closed after {len(buf)} of {n} bytes"
        buf += chunk
    return buf


def position(srv):
    with connect(srv) as s:
        s.sendall(struct.pack("<f", 2.0))
        return struct.unpack("<3f", recv_exactly(s, 12))


# ------------------------------------------------------------------ framing
def test_parser_splits_commands_across_and_within_reads():
    p = CommandParser()
    data = pack(7, 0.5) + pack(6, -0.25) + pack(0, 480, 640)
    assert p.feed(data[:5]) == []
    out = p.feed(data[5:12]) + p.feed(data[12:])
    assert out == [(7, (0.5,)), (6, (-0.25,)), (0, (480.0, 640.0))]


def test_parser_merge_mode_loses_the_second_command_like_the_original():
    p = CommandParser(merge_reads=True)
    assert p.feed(pack(7, 0.5) + pack(6, 0.5)) == [(7, (0.5,))]


def test_parser_resynchronises_on_bytes_that_are_not_opcodes():
    p = CommandParser()
    junk = struct.pack("<2f", 9.5, float("nan"))
    assert p.feed(junk + pack(2)) == [(2, ())]
    assert p.skipped_bytes == 8


# ------------------------------------------------------------------ the server
def test_a_client_written_from_the_seed_docs_aligns_the_pipe(server):
    """The seed's MATLAB loop, written from docs/seed.md alone: op 5 to the paper's start, then per
    iteration an image (bottom row first), the laser as max(R, G) - B > 250, OCamCalib
    back-projection onto the plane 666 mm ahead, a Kasa circle, PID with the seed's gains,
    speeds in m/s on ops 7 and 6."""
    ss = [-613.5313575065034, 0, 6.074792332342159e-04, -1.755490735537311e-07,
          2.449842232995912e-10]
    xc, yc = 960.5462213569594 - 1, 960.6391421585625 - 1  # 1-based -> 0-based
    c, d, e = 0.999956539600431, 2.132336434678594e-06, -8.627881999764250e-06
    inv_affine = np.linalg.inv(np.array([[c, d], [e, 1.0]]))

    def centre_of(img):
        rgb = img.astype(int)
        rows, cols = np.nonzero(np.maximum(rgb[..., 0], rgb[..., 1]) - rgb[..., 2] > 250)
        xy = np.column_stack([rows - xc, cols - yc]) @ inv_affine.T
        rho = np.hypot(xy[:, 0], xy[:, 1])
        z = np.polyval(ss[::-1], rho)
        s = 666.0 / -z
        x_right, y_up = xy[:, 1] * s, -xy[:, 0] * s  # camera X is down the rows, Y along cols
        a = np.column_stack([x_right, y_up, np.ones_like(x_right)])
        sol, *_ = np.linalg.lstsq(a, x_right**2 + y_up**2, rcond=None)  # Kasa
        return np.array([sol[0] / 2, sol[1] / 2])

    with connect(server) as s:
        s.sendall(struct.pack("<4f", 5, 300, 260, 0))
        time.sleep(0.01)  # the seed's client pauses between commands
        kp, ki, kd, dt = -100.0, -1.0, -1.0, 0.01
        integral, prev, errors = np.zeros(2), np.zeros(2), []
        for _ in range(40):
            s.sendall(struct.pack("<3f", 0, 1920, 1920))
            raw = np.frombuffer(recv_exactly(s, 1920 * 1920 * 3), np.uint8)
            img = raw.reshape(1920, 1920, 3)[::-1]  # bottom row first -> upright
            centre = centre_of(img)
            errors.append(np.hypot(*centre))
            err = -centre
            integral += err * dt
            u = (kp * err + ki * integral + kd * (err - prev) / dt) / 10000.0
            prev = err
            s.sendall(struct.pack("<2f", 7, u[0]))
            time.sleep(0.004)
            s.sendall(struct.pack("<2f", 6, u[1]))
            time.sleep(0.004)
    assert errors[0] == pytest.approx(math.hypot(300, 260), abs=2.0)  # the paper's start
    assert errors[-1] < 1.0
    assert errors[25] < 0.03 * errors[0]  # about 25 iterations, as in Fig. 7
    assert all(b < a + 0.5 for a, b in zip(errors, errors[1:], strict=False))  # monotonic


def test_position_units_axes_and_the_semantic_view(server):
    with connect(server) as s:
        s.sendall(pack(5, 100, -50, 12) + pack(7, 0.06) + pack(6, -0.03) + pack(2))
        x, y, rot = struct.unpack("<3f", recv_exactly(s, 12))
        assert (x, y, rot) == pytest.approx((101.0, -50.5, 12.0), abs=1e-4)  # m/s for 1/60 s
        s.sendall(pack(3, 1) + pack(0, 320, 320))
        sem = np.frombuffer(recv_exactly(s, 320 * 320 * 3), np.uint8).reshape(320, 320, 3)
        red = sem[..., 0] == 255
        assert red.sum() > 200 and np.all(sem[..., 1:] == 0) and np.all(sem[~red] == 0)
        s.sendall(pack(3, 0) + pack(4, 0) + pack(0, 320, 320))
        dark = np.frombuffer(recv_exactly(s, 320 * 320 * 3), np.uint8).reshape(320, 320, 3)
        rgb = dark.astype(int)
        assert not np.any(rgb[..., 0] - np.maximum(rgb[..., 1], rgb[..., 2]) > 60)  # laser off


def test_served_frames_are_the_projects_frames_bottom_row_first():
    srv = serve(laser_style="physical")
    try:
        from pipealign.envs.sensing.camera import camera_for_lens
        from pipealign.envs.world.render import FrameRenderer, RenderOptions
        from pipealign.envs.world.scene import Pipe, Scene

        with connect(srv) as s:
            s.sendall(pack(5, 40, -30, 0) + pack(0, 320, 320))
            raw = np.frombuffer(recv_exactly(s, 320 * 320 * 3), np.uint8).reshape(320, 320, 3)
        expect = FrameRenderer(camera_for_lens("seed", 320)).render(
            Scene(pipe=Pipe(centre_mm=(-40.0, 30.0))), RenderOptions(),
            np.random.SeedSequence([0, 0]))
        np.testing.assert_array_equal(raw[::-1], expect)
    finally:
        srv.shutdown()
        srv.server_close()


def test_oversized_and_malformed_requests_are_refused_and_logged(server, caplog):
    caplog.set_level(logging.WARNING, logger="pipealign.serve")
    for size in ((100000, 100000), (0, 640), (1.5, 640), (float("inf"), 2)):
        with connect(server) as s:
            s.sendall(pack(0, *size))
            assert s.recv(16) == b""  # closed, not hanging
    assert sum("refused" in r.message for r in caplog.records) >= 4
    assert any("100000" in r.message for r in caplog.records)
    with connect(server) as s:  # a non-finite move is refused, the connection stays
        s.sendall(pack(5, 1, 2, 0) + pack(7, float("nan")) + pack(2))
        assert struct.unpack("<3f", recv_exactly(s, 12))[:2] == (1.0, 2.0)


def test_the_server_survives_disconnects_mid_frame_and_concurrent_clients(server):
    for _ in range(5):  # ask for a big frame and leave
        s = connect(server)
        s.sendall(pack(0, 1920, 1920))
        s.recv(1000)
        s.close()
    results, errors = [], []

    def client(k):
        try:
            c = SeedClient(*server.server_address[:2])
            for _ in range(5):
                img = c.image(240, 320)
                results.append(img.shape)
                c.position()
            c.close()
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=client, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not errors and results == [(240, 320, 3)] * 30
    base = threading.active_count()
    for _ in range(30):
        connect(server).close()
    time.sleep(0.3)
    assert threading.active_count() <= base + 1  # handler threads end with their connections


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=200))
def test_fuzz_random_bytes_never_kill_the_server(server, data):
    s = connect(server)
    try:
        s.sendall(data)
        s.settimeout(0.05)
        try:
            while s.recv(1 << 20):  # drain any reply (a random op 0 may ask for an image)
                pass
        except (TimeoutError, OSError):
            pass
    finally:
        s.close()
    assert len(position(server)) == 3  # still serving


def test_clients_beyond_the_limit_are_refused_and_logged(caplog):
    caplog.set_level(logging.WARNING, logger="pipealign.serve")
    srv = serve(max_clients=2, slot_wait_s=0)  # no wait for a slot (tests/test_serve_bounds.py waits)
    try:
        held = [SeedClient(*srv.server_address[:2]) for _ in range(2)]
        for c in held:
            c.position()  # both served
        with connect(srv) as s:
            s.sendall(pack(2))
            assert s.recv(16) == b""  # the third is closed at once
        assert any("already connected" in r.message for r in caplog.records)
        held[0].close()
        time.sleep(0.2)
        assert len(position(srv)) == 3  # a slot is free again
        held[1].close()
    finally:
        srv.shutdown()
        srv.server_close()


def test_merge_reads_emulates_the_original(caplog):
    srv = serve(merge_reads=True)
    try:
        with connect(srv) as s:
            s.sendall(pack(5, 0, 0, 0))
            time.sleep(0.05)
            s.sendall(pack(7, 0.06) + pack(7, 0.06))  # back to back: the second is lost
            time.sleep(0.05)
            s.sendall(pack(2))
            x, _, _ = struct.unpack("<3f", recv_exactly(s, 12))
        assert x == pytest.approx(1.0, abs=1e-4)
    finally:
        srv.shutdown()
        srv.server_close()


def test_record_and_replay(tmp_path):
    rec = tmp_path / "session.jsonl"
    a = serve(record=rec)
    try:
        c = SeedClient(*a.server_address[:2])
        c.send(5, 10, 20, 0)
        c.send(7, 0.03)
        c.image(120, 160)
        c.send(6, -0.06)
        assert c.position()[:2] == pytest.approx((10.5, 19.0), abs=1e-4)
        c.close()
    finally:
        a.shutdown()
        a.server_close()
    lines = [json.loads(x) for x in rec.read_text().splitlines()]
    assert [x["op"] for x in lines] == [5, 7, 0, 6, 2]
    b = serve()
    try:
        assert replay(rec, *b.server_address[:2]) == 5
        assert position(b)[:2] == pytest.approx((10.5, 19.0), abs=1e-4)
    finally:
        b.shutdown()
        b.server_close()


# ------------------------------------------------------------------ the unity backend
def run(env, steps):
    obs, info = env.reset()
    out = [obs["centre_mm"].copy()]
    truth = [info["true_centre_mm"]]
    for _ in range(steps):
        obs, _, term, trunc, info = env.step(-3.0 * obs["centre_mm"])
        out.append(obs["centre_mm"].copy())
        truth.append(info["true_centre_mm"])
        if term or trunc:
            break
    return np.array(out), np.array(truth)


def test_unity_backend_measures_what_the_in_process_env_does():
    srv = serve(laser_style="physical")
    try:
        port = srv.server_address[1]
        kw = dict(resolution=320, horizon_steps=60)
        local, local_truth = run(PipeAlignEnv(**kw), 60)
        env = PipeAlignEnv(**kw, backend="unity", unity={"port": port})
        remote, remote_truth = run(env, 60)
        env.close()
        # The paper's step disturbance at 0.6 s is inside this horizon.
        np.testing.assert_allclose(remote_truth, local_truth, atol=1e-3)
        np.testing.assert_allclose(remote, local, atol=2e-3)  # float32 on the wire
    finally:
        srv.shutdown()
        srv.server_close()


def test_unity_backend_with_the_default_unlit_laser_and_a_dropped_connection(server):
    env = PipeAlignEnv(resolution=320, horizon_steps=40, backend="unity",
                       unity={"port": server.server_address[1]})
    obs, info = env.reset()
    assert bool(obs["valid"][0])
    assert np.allclose(obs["centre_mm"], info["true_centre_mm"], atol=1.0)
    env.remote._sock.close()  # the link drops: the next call reconnects
    for k in range(39):  # servo, then hold still so the delayed measurement catches up
        obs, _, term, trunc, info = env.step(-3.0 * obs["centre_mm"] if k < 25 else np.zeros(2))
    assert bool(obs["valid"][0]) and not term
    assert np.allclose(obs["centre_mm"], info["true_centre_mm"], atol=1.0)
    env.close()


def test_unity_backend_says_clearly_when_nothing_listens():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens there
    env = PipeAlignEnv(resolution=320, backend="unity",
                       unity={"port": port, "timeout_s": 1.0})
    env.remote.retries = 1
    with pytest.raises(ConnectionError, match=f"no simulator listening at 127.0.0.1:{port}"):
        env.reset()
    with pytest.raises(ValueError, match="sensing"):
        load_env_config({"backend": "unity", "sensing": "fast"})


def test_the_benchmark_runner_works_against_a_served_simulator(server, tmp_path):
    from pipealign.cli import main

    port = server.server_address[1]
    cfg = tmp_path / "remote.yaml"
    cfg.write_text(f"""
name: remote
env: {{preset: lunette, resolution: 320, horizon_steps: 150, backend: unity,
       unity: {{port: {port}}}}}
scenarios: {{kind: random, n: 2, master_seed: 3, radius_mm: 60, step_radius_mm: 30}}
controllers:
  - {{name: pid_pbvs}}
  - {{name: time_optimal_oracle}}
run: {{workers: 1, bootstrap_samples: 200}}
""")
    out = tmp_path / "out"
    assert main(["bench", str(cfg), "--store", str(tmp_path / "s"), "--out", str(out),
                 "--no-progress"]) == 0
    import csv

    with open(out / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and all(r["failed"] == "False" and r["failure"] == "" for r in rows)
    assert main(["bench", str(cfg), "--workers", "2", "--store", str(tmp_path / "s")]) == 2


def test_serve_on_a_busy_port_is_a_clear_error(server, capsys):
    from pipealign.cli import main

    assert main(["serve", "--port", str(server.server_address[1])]) == 2
    assert "cannot listen on 127.0.0.1" in capsys.readouterr().err


def test_replay_and_serve_refuse_bad_input_clearly(tmp_path, capsys):
    from pipealign.cli import main

    bad = tmp_path / "bad.jsonl"
    bad.write_text('{"client": 1, "op": 2, "values": []}\nnot json\n')
    assert main(["replay", str(bad)]) == 2
    assert "line 2: not a recorded command" in capsys.readouterr().err
    assert main(["replay", str(tmp_path / "missing.jsonl")]) == 2
    assert "cannot read the recording" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["serve", "--port", "70000"])
    assert "a port lies in 0..65535" in capsys.readouterr().err
