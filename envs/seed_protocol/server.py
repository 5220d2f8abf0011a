"""The seed's simulator protocol (``docs/seed.md``), both ways.

``SeedServer`` serves this project's simulator to clients written for the authors' Unity
simulator (``pipealign serve``); ``SeedClient`` talks to any server that speaks the protocol
(the Unity simulator itself, or ``pipealign serve``), for ``PipeAlign-v0``'s ``unity`` backend.

Wire format, as the seed's: a command is little-endian float32 values, the first the opcode;
each op has a fixed length (``COMMAND_FLOATS``). Replies: op 0 an RGB24 image, W*H*3 bytes,
**bottom row first** (Unity's raw texture order). A client that flips the rows back gets the
frame upright, as this project renders it (row 0 at the top, x to the right, y up); so does
the seed's MATLAB client, which reshapes the buffer column-major to (3, W, H) and rotates the
(W, H) result by 90 degrees counter-clockwise. Op 2 replies three float32, the rig's x, y
(mm) and rotation (deg). No other op replies.

Choices made against the seed's documentation:
- Ops 5, 6 and 7 move the camera-and-laser rig, not the pipe: the pipe's centre as the camera
  sees it is minus the rig's position, so op 5 with (300, 260) puts the measured centre at
  (-300, -260) mm, and a positive speed on op 7 (op 6) lowers the measured horizontal
  (vertical) centre. Speeds are m/s; a move lasts one ``frame_time_s`` (1/60 s default).
- Op 5's rotation is stored and reported by op 2; a round pipe looks the same at any
  rotation, so it changes no image.
- The laser is drawn as Unity draws it, unlit saturated red (``laser_style="unlit"``, the
  default): the seed's client keeps as laser the pixels with max(R, G) - B > 250, which a
  physically lit red line on a grey wall never reaches. ``laser_style="physical"`` serves this
  project's frames unchanged (then the ``unity`` backend measures exactly what the in-process
  env does).
- Op 3 with mode 1 gives the semantic view: the laser saturated red (255, 0, 0) on black.
- Framing: commands are split by their op's length, so a read that holds one command and part
  of the next loses nothing. ``merge_reads=True`` emulates the original instead: at most 28
  bytes every 3 ms, one command per read, the rest of the read dropped.
- Safety (the protocol has no error reply, so a refusal is the server's log line): a size
  outside ``1..max_side`` or over ``max_image_bytes``, or a non-finite value, is refused with a
  logged reason (an image refused closes the connection, since the client would otherwise wait
  for bytes that never come); bytes that are not an opcode are skipped 4 at a time. A finite
  move past the rig's travel (``travel_mm`` on each axis, the pipe's diameter by default) is
  clamped to it, logged, so the shared rig's position always fits op 2's float32. One
  connection's bad bytes never stop the server or other clients.
- Bounds: the renderers, one per frame size, are shared by every connection and kept in a
  small LRU pool (:class:`RendererPool`: at most ``max_renderers`` and ``max_pixels`` pixels
  in all, whatever sizes are asked); an idle connection is closed after ``idle_timeout_s``;
  a client beyond ``max_clients`` waits up to ``slot_wait_s`` for a free slot, then is closed
  with a logged reason.
"""

from __future__ import annotations

import json
import logging
import math
import socket
import socketserver
import struct
import threading
import time
from collections import OrderedDict
from contextlib import contextmanager
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from ..sensing.camera import OcamCamera, camera_for_lens
from ..sensing.geometry import LaserPlane
from ..sensing.perception import laser_score
from ..world.render import FrameRenderer, RenderOptions
from ..world.scene import Pipe, Scene
from .wire import OP_NAMES, PORT, READ_BYTES, CommandParser, ProtocolError, image_size

log = logging.getLogger("pipealign.serve")


@lru_cache(maxsize=8)
def frame_camera(lens: str, height: int, width: int) -> OcamCamera:
    """The camera of an ``height x width`` frame: the configured lens at that size (square),
    or the seed lens scaled to the shorter side and centred."""
    if height == width:
        return camera_for_lens(lens, width)
    base = camera_for_lens(lens, min(height, width))
    return OcamCamera(ss=base.ss, centre=((height - 1) / 2, (width - 1) / 2), affine=base.affine,
                      width=width, height=height, fov_deg=base.fov_deg)


@dataclass
class RigState:
    """What the server simulates: the rig's position (mm, x right, y up) and the switches."""

    x_mm: float = 0.0
    y_mm: float = 0.0
    rotation_deg: float = 0.0
    laser_on: bool = True
    semantic: bool = False


class SeedSimulator:
    """The scene behind the server: one rig, shared by every client (as the Unity scene is)."""

    def __init__(self, lens: str = "seed", pipe_diameter_mm: float = 1220.0,
                 laser_distance_mm: float = 666.0, render: RenderOptions | None = None,
                 frame_time_s: float = 1 / 60, noise_seed: int = 0, laser_style: str = "unlit",
                 travel_mm: float | None = None):
        if laser_style not in ("unlit", "physical"):
            raise ValueError(f"laser_style must be 'unlit' or 'physical', got {laser_style!r}")
        # Past the pipe's radius the view is black already; the bound keeps op 2 in float32.
        self.travel_mm = float(travel_mm if travel_mm is not None else pipe_diameter_mm)
        if not (0 < self.travel_mm < 1e30):
            raise ValueError(f"travel_mm must be a positive finite distance, got {travel_mm}")
        self.laser_style = laser_style
        self.lens = lens
        self.pipe_diameter_mm = pipe_diameter_mm
        self.laser = LaserPlane(laser_distance_mm)
        self.render_options = render or RenderOptions()
        self.frame_time_s = frame_time_s
        self.noise_seed = noise_seed
        self.state = RigState()
        self.lock = threading.Lock()

    def apply(self, op: int, v: tuple[float, ...]) -> bool:
        """Ops without a reply (1, 3 to 7); True when a move was clamped to the travel.
        ProtocolError (the rig untouched) for a non-finite value."""
        if not all(math.isfinite(x) for x in v):
            raise ProtocolError(f"op {op} ({OP_NAMES[op]}): non-finite value {v}")
        s, t = self.state, self.travel_mm
        with self.lock:
            x, y = s.x_mm, s.y_mm
            if op == 3:
                s.semantic = v[0] >= 0.5
            elif op == 4:
                s.laser_on = v[0] >= 0.5
            elif op == 5:
                x, y, s.rotation_deg = v
            elif op == 6:
                y = s.y_mm + v[0] * 1000.0 * self.frame_time_s
            elif op == 7:
                x = s.x_mm + v[0] * 1000.0 * self.frame_time_s
            # op 1 drives a mobile robot: nothing to do for a pipe.
            s.x_mm, s.y_mm = min(max(x, -t), t), min(max(y, -t), t)  # float64: x, y are finite
            return (s.x_mm, s.y_mm) != (x, y)

    def position(self) -> bytes:
        with self.lock:
            return struct.pack("<3f", self.state.x_mm, self.state.y_mm, self.state.rotation_deg)

    def frame(self, renderer: FrameRenderer, frame_index: int) -> np.ndarray:
        """The current view as (H, W, 3) uint8, row 0 at the top (black when the rig is
        outside the pipe)."""
        cam = renderer.camera
        with self.lock:
            s = RigState(**vars(self.state))
        centre = (-s.x_mm, -s.y_mm)
        if math.hypot(*centre) >= self.pipe_diameter_mm / 2:
            return np.zeros((cam.height, cam.width, 3), np.uint8)
        scene = Scene(pipe=Pipe(self.pipe_diameter_mm, centre), laser=self.laser)
        options = self.render_options
        if not s.laser_on:
            options = replace(options, laser_on=False)
        seed = np.random.SeedSequence([self.noise_seed, frame_index])
        img = renderer.render(scene, options, seed)
        if s.semantic:
            laser = laser_score(img, 0) > 40.0
            out = np.zeros_like(img)
            out[laser, 0] = 255
            return out
        if self.laser_style == "unlit":
            return _unlit_laser(img)
        return img


def _unlit_laser(img: np.ndarray) -> np.ndarray:
    """The frame with its laser line repainted pure red where it is bright (the line's core),
    blended at its edges, as a renderer that draws the laser as an unlit mesh would."""
    r, g, b = cv2.split(img)
    score = cv2.subtract(cv2.subtract(r, cv2.max(g, b)), cv2.absdiff(g, b))  # laser_score, >= 0
    found = cv2.findNonZero(cv2.threshold(score, 15, 255, cv2.THRESH_BINARY)[1])
    out = img.copy()
    if found is None:
        return out
    found = found.reshape(-1, 2)
    cols, rows = found[:, 0], found[:, 1]  # the line: a few thousand pixels
    alpha = np.minimum((score[rows, cols].astype(np.float32) - 15.0) / 50.0, 1.0)[:, None]
    px = out[rows, cols].astype(np.float32)
    out[rows, cols] = (px * (1.0 - alpha) + np.array([255.0, 0.0, 0.0]) * alpha + 0.5).astype(np.uint8)
    return out


class RendererPool:
    """The frame renderers of every connection, one per frame size, the least recently used
    dropped first: at most ``max_renderers`` of them and ``max_pixels`` pixels in all, whatever
    sizes the clients ask for (a renderer holds 23-26 bytes a pixel, measured: ~85 MB at
    1920 x 1920, ~430 MB at 4096 x 4096). One frame is drawn at a time, server-wide: a
    renderer's first frame needs about twice its size again while it draws, and drawing
    frames side by side would add those up."""

    def __init__(self, lens: str, max_renderers: int = 4, max_pixels: int = 4096 * 4096):
        if max_renderers < 1 or max_pixels < 1:
            raise ValueError("max_renderers and max_pixels must be at least 1")
        self.lens, self.max_renderers, self.max_pixels = lens, max_renderers, max_pixels
        self._idle: OrderedDict[tuple[int, int], FrameRenderer] = OrderedDict()  # oldest first
        self._drawing: tuple[int, int] | None = None
        self._lock = threading.Lock()  # held while a frame is drawn

    def sizes(self) -> list[tuple[int, int]]:
        """The (height, width) of every renderer held now, idle or drawing."""
        return [*self._idle, *([self._drawing] if self._drawing else [])]

    @contextmanager
    def renderer(self, height: int, width: int):
        """The renderer of ``height x width`` frames, for this thread alone until the block ends
        (copy the frame out of its buffer inside it). ProtocolError for more than the budget."""
        if height * width > self.max_pixels:
            raise ProtocolError(f"image of {height} x {width} px exceeds the renderers' budget "
                                f"of {self.max_pixels} px")
        key = (height, width)
        with self._lock:
            r = self._idle.pop(key, None)
            while r is None and self._idle and (
                    len(self._idle) + 1 > self.max_renderers
                    or sum(h * w for h, w in self._idle) + height * width > self.max_pixels):
                self._idle.popitem(last=False)  # dropped before the new one is built
            self._drawing = key
            try:
                if r is None:
                    r = FrameRenderer(frame_camera(self.lens, height, width))
                yield r
                self._idle[key] = r  # a renderer that failed mid-frame is not trusted again
            finally:
                self._drawing = None


class SeedServer(socketserver.ThreadingTCPServer):
    """``pipealign serve``: the protocol on a TCP socket, a thread per client.

    Each connection has its own frame counter (from 0); the rig they move is shared, and so are
    the renderers (:class:`RendererPool`, one per frame size), so a frame's slowly redrawn
    background may carry the noise of another client's frame. A connection silent for
    ``idle_timeout_s`` is closed; at most ``max_clients`` are served at once, and one more
    waits up to ``slot_wait_s`` for a slot (at most ``max_clients`` wait), then is closed, each
    refusal logged with its reason.
    """

    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, simulator: SeedSimulator, host: str = "127.0.0.1", port: int = PORT,
                 merge_reads: bool = False, max_side: int = 2048,
                 max_image_bytes: int = 64 * 2**20, record: str | Path | None = None,
                 idle_timeout_s: float = 30.0, max_clients: int = 8, slot_wait_s: float = 30.0,
                 max_renderers: int = 4, max_renderer_pixels: int | None = None):
        if not (idle_timeout_s > 0 and slot_wait_s >= 0 and max_clients >= 1):
            raise ValueError("idle_timeout_s must be > 0, slot_wait_s >= 0 and max_clients >= 1")
        self.simulator = simulator
        self.merge_reads = merge_reads
        self.max_side = max_side
        self.max_image_bytes = max_image_bytes
        self.idle_timeout_s = idle_timeout_s
        self.slot_wait_s = slot_wait_s
        # Two frames of the largest side by default (2048 px: about 200 MB of renderers).
        pixels = max_renderer_pixels or max(2 * 2048 * 2048, max_side * max_side)
        self.renderers = RendererPool(simulator.lens, max_renderers, pixels)
        self._record = None
        self._record_lock = threading.Lock()
        self.max_clients = max_clients
        self._clients = 0
        self._active = 0
        self._waiting = 0
        self._count_lock = threading.Condition()
        super().__init__((host, port), _Handler)  # binds: fails before any file is opened
        if record:
            self._record = open(record, "a", buffering=1)  # noqa: SIM115 (closed in server_close)

    def server_close(self) -> None:
        super().server_close()
        if self._record:
            self._record.close()
            self._record = None

    def record(self, client: int, op: int, values) -> None:
        if self._record:
            with self._record_lock:
                self._record.write(json.dumps({"t": round(time.time(), 6), "client": client,
                                               "op": op, "values": list(values)}) + "\n")

    def start(self) -> threading.Thread:
        """Serve in a background thread (tests, benchmarks); ``shutdown()`` stops it."""
        t = threading.Thread(target=self.serve_forever, name="seed-server", daemon=True)
        t.start()
        return t

    def admit(self) -> tuple[int, bool]:
        """(the new client's number, whether it got a slot): at once if one is free, else
        after waiting up to ``slot_wait_s``; a refusal is logged with its reason."""
        with self._count_lock:
            self._clients += 1
            client = self._clients
            if self._active >= self.max_clients and self._waiting >= self.max_clients:
                log.warning("client %d refused: %d clients already connected and %d waiting",
                            client, self._active, self._waiting)
                return client, False
            if self._active >= self.max_clients and self.slot_wait_s > 0:
                log.info("client %d waits up to %g s: %d clients already connected", client,
                         self.slot_wait_s, self._active)
            self._waiting += 1
            try:
                free = self._count_lock.wait_for(lambda: self._active < self.max_clients,
                                                 self.slot_wait_s)
            finally:
                self._waiting -= 1
            if not free:
                log.warning("client %d refused: %d clients already connected (waited %g s; an "
                            "idle one is closed after %g s)", client, self._active,
                            self.slot_wait_s, self.idle_timeout_s)
                return client, False
            self._active += 1
            return client, True

    def leave(self) -> None:
        with self._count_lock:
            self._active -= 1
            self._count_lock.notify()


class _Handler(socketserver.BaseRequestHandler):
    def handle(self) -> None:
        srv: SeedServer = self.server  # type: ignore[assignment]
        client, admitted = srv.admit()
        if not admitted:
            return
        try:
            self._serve(srv, client)
        finally:
            srv.leave()

    def _serve(self, srv: SeedServer, client: int) -> None:
        sock: socket.socket = self.request
        sock.settimeout(srv.idle_timeout_s)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        parser = CommandParser(srv.merge_reads)
        frames, clamped = 0, 0
        log.info("client %d connected from %s:%d", client, *self.client_address[:2])
        try:
            while True:
                data = sock.recv(READ_BYTES if srv.merge_reads else 1 << 16)
                if not data:
                    break
                for op, v in parser.feed(data):
                    log.debug("client %d: op %d %s %s", client, op, OP_NAMES[op], v)
                    srv.record(client, op, v)
                    if op == 0:
                        h, w = image_size(v, srv.max_side, srv.max_image_bytes)
                        with srv.renderers.renderer(h, w) as r:  # the copy leaves the renderer's buffer
                            reply = np.ascontiguousarray(srv.simulator.frame(r, frames)[::-1])
                        frames += 1
                        sock.sendall(reply.data)  # the renderer is free while a slow client reads
                        del reply
                    elif op == 2:
                        sock.sendall(srv.simulator.position())
                    else:
                        try:
                            if srv.simulator.apply(op, v):
                                clamped += 1
                                (log.warning if clamped == 1 else log.debug)(
                                    "client %d: op %d %s %s clamped to the travel +-%g mm%s", client, op,
                                    OP_NAMES[op], v, srv.simulator.travel_mm,
                                    " (further clamps logged at debug level)" if clamped == 1 else "")
                        except ProtocolError as exc:
                            log.warning("client %d: refused: %s", client, exc)
                if srv.merge_reads:
                    time.sleep(0.003)
        except ProtocolError as exc:
            log.warning("client %d: refused, closing: %s", client, exc)
        except TimeoutError:
            log.info("client %d: nothing sent or read for %g s, closing the connection", client,
                     srv.idle_timeout_s)
        except (ConnectionError, OSError) as exc:
            log.info("client %d: connection lost (%s)", client, exc)
        except Exception:  # a bug must cost one connection, never the server
            log.exception("client %d: internal error, closing the connection", client)
        finally:
            if parser.skipped_bytes:
                log.warning("client %d: skipped %d bytes that were not commands", client,
                            parser.skipped_bytes)
            log.info("client %d disconnected after %d frames", client, frames)
