"""The seed's protocol: serve this simulator over the authors' Unity TCP protocol, and replay
a recorded session to a server."""

from __future__ import annotations

import argparse

from pipealign.cli.arguments import Verb, port

GROUP = "the seed's protocol"


def cmd_serve(args) -> int:
    import logging

    from pipealign.envs.config import load_env_config
    from pipealign.envs.seed_protocol import SeedServer, SeedSimulator
    from pipealign.envs.world.render import RenderOptions

    logging.basicConfig(level=getattr(logging, args.log_level.upper()),
                        format="%(asctime)s %(levelname)s %(message)s")
    cfg = load_env_config(args.config) if args.config else load_env_config()
    r = cfg.render
    sim = SeedSimulator(cfg.lens, cfg.pipe_diameter_mm, cfg.laser_distance_mm,
                        RenderOptions(noise_sigma=r.noise_sigma, laser_power=r.laser_power,
                                      glare_spots=r.glare_spots, reflection_ring=r.reflection_ring,
                                      far_object=r.far_object),
                        frame_time_s=args.frame_time, noise_seed=args.noise_seed,
                        laser_style=args.laser_style)
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        logging.warning("serving on %s: reachable from other machines", args.host)
    try:
        server = SeedServer(sim, args.host, args.port, merge_reads=args.merge_reads,
                            max_side=args.max_side, record=args.record,
                            max_clients=args.max_clients)
    except OSError as exc:
        raise ValueError(f"cannot listen on {args.host}:{args.port} ({exc})") from None
    with server:
        logging.info("serving the seed's protocol on %s:%d (Ctrl-C stops)", *server.server_address[:2])
        try:
            server.serve_forever()
        except KeyboardInterrupt:
            pass
    return 0


def serve_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default="127.0.0.1",
                   help="address to bind (default loopback only; 0.0.0.0 exposes it)")
    p.add_argument("--port", type=port, default=55001)
    p.add_argument("--config", default=None, help="env config (YAML): lens, pipe, laser, render")
    p.add_argument("--frame-time", type=float, default=1 / 60, metavar="S",
                   help="how long a move command (ops 6, 7) lasts (default 1/60 s)")
    p.add_argument("--noise-seed", type=int, default=0, help="sensor noise seed")
    p.add_argument("--laser-style", choices=("unlit", "physical"), default="unlit",
                   help="unlit: pure red like Unity's (the seed client's threshold needs it); "
                   "physical: this project's frames unchanged")
    p.add_argument("--merge-reads", action="store_true",
                   help="emulate the original: 28-byte reads every 3 ms, one command per read")
    p.add_argument("--max-side", type=int, default=2048, help="largest image side served (px; "
                   "default 2048, above the seed's 1920: a larger side costs about 25 bytes a "
                   "pixel per renderer kept, and more while its first frame is drawn)")
    p.add_argument("--max-clients", type=int, default=8, help="connections served at once")
    p.add_argument("--record", default=None, metavar="FILE",
                   help="append every command to FILE (JSON lines) for pipealign replay")
    p.add_argument("--log-level", default="info", choices=("debug", "info", "warning"))


def cmd_replay(args) -> int:
    from pipealign.envs.seed_protocol import replay

    n = replay(args.record, args.host, args.port, args.client)
    print(f"replayed {n} commands to {args.host}:{args.port}")
    return 0


def replay_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("record")
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=port, default=55001)
    p.add_argument("--client", type=int, default=None, help="only this client's commands")


VERBS = (
    Verb('serve', "serve this simulator over the seed's Unity TCP protocol",
         serve_arguments, cmd_serve),
    Verb('replay', "send a recorded session (serve --record) to a server",
         replay_arguments, cmd_replay),
)
