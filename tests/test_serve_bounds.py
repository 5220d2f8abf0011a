"""``pipealign serve`` under attack: absurd commands never corrupt the shared rig, the
renderers are bounded whatever sizes are asked, an idle connection cannot lock others out, a
client beyond the cap is served or told why (in the log: the protocol has no error reply), and
the parser and the server survive random and malformed messages (hypothesis)."""

import logging
import math
import socket
import struct
import threading

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipealign.envs.seed_protocol import (
    COMMAND_FLOATS,
    CommandParser,
    ProtocolError,
    SeedServer,
    SeedSimulator,
    pack,
)
from pipealign.envs.seed_protocol.server import RendererPool

F32_MAX = float(np.finfo(np.float32).max)


def serve(**kw):
    sim_kw = {k: kw.pop(k) for k in ("travel_mm",) if k in kw}
    srv = SeedServer(SeedSimulator(**sim_kw), port=0, **kw)
    srv.start()
    return srv


def stop(srv):
    srv.shutdown()
    srv.server_close()


@pytest.fixture(scope="module")
def server():
    srv = serve()
    yield srv
    stop(srv)


def connect(srv, timeout=10) -> socket.socket:
    s = socket.create_connection(srv.server_address[:2], timeout=timeout)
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
        s.sendall(pack(2))
        return struct.unpack("<3f", recv_exactly(s, 12))


def assert_rig_sound(srv):
    x, y, rot = position(srv)
    travel = srv.simulator.travel_mm
    assert all(math.isfinite(v) for v in (x, y, rot))
    assert abs(x) <= travel and abs(y) <= travel


# ------------------------------------------------------------------ commands
def test_an_absurd_move_is_clamped_to_the_travel_and_every_client_still_reads_the_rig(caplog):
    caplog.set_level(logging.WARNING, logger="pipealign.serve")
    srv = serve()
    try:
        travel = srv.simulator.travel_mm
        assert travel == 1220.0  # the pipe's diameter by default
        with connect(srv) as s:
            s.sendall(pack(7, 3e38) + pack(7, 3e38) + pack(6, -F32_MAX) + pack(2))
            assert struct.unpack("<3f", recv_exactly(s, 12))[:2] == (travel, -travel)
            s.sendall(pack(5, 3e38, -3e38, 12.5) + pack(2))
            assert struct.unpack("<3f", recv_exactly(s, 12)) == (travel, -travel, 12.5)
            s.sendall(pack(0, 64, 64))  # outside the pipe: a black frame, still served
            assert not np.frombuffer(recv_exactly(s, 64 * 64 * 3), np.uint8).any()
        assert position(srv) == (travel, -travel, 12.5)  # another client reads it too
        with connect(srv) as s:  # and moves back from the end stop
            s.sendall(pack(7, -0.06) + pack(2))
            assert struct.unpack("<3f", recv_exactly(s, 12))[0] == pytest.approx(travel - 1.0)
        assert any("clamped to the travel" in r.message for r in caplog.records)
    finally:
        stop(srv)


def test_the_travel_is_configurable_and_checked():
    assert SeedSimulator(travel_mm=500).travel_mm == 500.0
    for bad in (0, -1, float("inf"), float("nan")):
        with pytest.raises(ValueError, match="travel_mm"):
            SeedSimulator(travel_mm=bad)
    sim = SeedSimulator(travel_mm=100)
    assert sim.apply(7, (60.0,)) and sim.state.x_mm == 100.0  # 1000 mm in one frame: clamped
    assert not sim.apply(7, (-0.6,)) and sim.state.x_mm == pytest.approx(90.0)
    with pytest.raises(ProtocolError):
        sim.apply(5, (float("nan"), 0.0, 0.0))
    assert sim.state.x_mm == pytest.approx(90.0)  # a refused command leaves the rig as it was


# ------------------------------------------------------------------ renderers
def test_the_renderer_pool_keeps_few_renderers_and_drops_the_least_recently_used():
    pool = RendererPool("seed", max_renderers=3, max_pixels=10**6)
    for size in [(64, 64), (32, 32), (16, 16), (64, 64), (48, 48)]:  # (64, 64) used again
        with pool.renderer(*size):
            pass
    assert set(pool.sizes()) == {(64, 64), (16, 16), (48, 48)}  # 4 is one too many: (32, 32) went


def test_the_renderer_pool_keeps_its_pixel_budget_whatever_sizes_are_asked():
    pool = RendererPool("seed", max_renderers=10, max_pixels=2 * 64 * 64)
    for size in [(64, 64), (32, 64)]:
        with pool.renderer(*size):
            pass
    assert set(pool.sizes()) == {(64, 64), (32, 64)}
    with pool.renderer(64, 63):  # 4096 + 2048 + 4032 px is too many: the oldest goes
        assert set(pool.sizes()) == {(32, 64), (64, 63)}
    with pytest.raises(ProtocolError, match="budget"):
        with pool.renderer(64, 129):  # more than the whole budget: refused, never waited for
            pass
    with pytest.raises(ValueError):
        RendererPool("seed", max_renderers=0)


def test_a_renderer_in_use_is_never_handed_to_a_second_thread_nor_dropped():
    pool = RendererPool("seed", max_renderers=1, max_pixels=64 * 64)
    got = []

    def other():
        with pool.renderer(32, 32) as r:
            got.append(r)

    with pool.renderer(64, 64) as first:
        t = threading.Thread(target=other)
        t.start()
        t.join(0.3)
        assert t.is_alive() and not got  # waits: the one renderer allowed is drawing
        assert pool.sizes() == [(64, 64)]
    t.join(10)
    assert got and got[0] is not first and pool.sizes() == [(32, 32)]


def test_many_distinct_frame_sizes_keep_the_renderers_within_the_bound(server):
    with connect(server) as s:
        for side in range(40, 40 + 8 * 20, 20):
            for h, w in ((side, side), (side, side + 4)):
                s.sendall(pack(0, h, w))
                recv_exactly(s, h * w * 3)
    held = server.renderers.sizes()
    assert 1 <= len(held) <= server.renderers.max_renderers
    assert sum(h * w for h, w in held) <= server.renderers.max_pixels


# ------------------------------------------------------------------ connections
def test_idle_connections_time_out_and_a_ninth_client_is_served(caplog):
    caplog.set_level(logging.INFO, logger="pipealign.serve")
    srv = serve(idle_timeout_s=2, max_clients=8, slot_wait_s=20)
    try:
        idle = []
        for _ in range(8):  # each holds a slot once it is served, then says nothing
            idle.append(connect(srv))
            idle[-1].sendall(pack(2))
            recv_exactly(idle[-1], 12)
        assert len(position(srv)) == 3  # the ninth waits for a slot and is answered
        assert any("nothing sent or read" in r.message for r in caplog.records)
        for s in idle:
            assert s.recv(16) == b""  # the server closed the idle ones
            s.close()
    finally:
        stop(srv)


def test_a_client_beyond_the_cap_is_told_why_when_no_slot_frees(caplog):
    caplog.set_level(logging.INFO, logger="pipealign.serve")
    srv = serve(idle_timeout_s=30, max_clients=2, slot_wait_s=0.3)
    try:
        held = [connect(srv) for _ in range(2)]
        for s in held:
            s.sendall(pack(2))
            recv_exactly(s, 12)
        with connect(srv) as s:
            s.sendall(pack(2))
            assert s.recv(16) == b""  # closed after the wait, not left hanging
        refusals = [r.message for r in caplog.records if "refused" in r.message]
        assert refusals and "already connected" in refusals[0] and "waited 0.3 s" in refusals[0]
        assert any("waits up to 0.3 s" in r.message for r in caplog.records)
        held[0].close()
        assert len(position(srv)) == 3  # a freed slot is given to the next client
        held[1].close()
    finally:
        stop(srv)


# ------------------------------------------------------------------ fuzzing
floats32 = st.floats(width=32, allow_nan=True, allow_infinity=True)
commands = st.one_of(
    st.tuples(st.sampled_from([1, 3, 4, 5, 6, 7]), st.lists(floats32, min_size=0, max_size=7)),
    st.tuples(st.just(0), st.tuples(st.one_of(st.integers(-3, 40).map(float), floats32),
                                    st.one_of(st.integers(-3, 40).map(float), floats32))),
    st.tuples(st.just(2), st.just(())),
)
messages = st.lists(st.one_of(commands.map(lambda c: pack(c[0], *c[1])), st.binary(max_size=24)),
                    max_size=12)


@settings(max_examples=150, deadline=None)
@given(st.binary(max_size=300), st.lists(st.integers(0, 300), max_size=6))
def test_fuzz_the_parser_never_raises_and_is_blind_to_how_bytes_are_split(data, cuts):
    whole = CommandParser().feed(data)
    parser, pieces = CommandParser(), []
    bounds = sorted({0, len(data), *[c for c in cuts if c < len(data)]})
    for a, b in zip(bounds, bounds[1:], strict=False):
        pieces += parser.feed(data[a:b])
    assert pieces == whole
    for op, values in whole:
        assert op in COMMAND_FLOATS and len(values) == COMMAND_FLOATS[op] - 1


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(messages)
def test_fuzz_malformed_messages_never_crash_the_server_nor_corrupt_the_rig(server, parts):
    s = connect(server)
    try:
        s.sendall(b"".join(parts))
        s.settimeout(0.05)
        try:
            while s.recv(1 << 20):  # drain replies: images and positions
                pass
        except (TimeoutError, OSError):
            pass
    finally:
        s.close()
    assert_rig_sound(server)  # still serving, the rig finite and within its travel
    held = server.renderers.sizes()
    assert len(held) <= server.renderers.max_renderers
