"""The seed's simulator protocol (``docs/seed.md``): the wire format, a server of this
project's simulator for clients written against the authors' Unity simulator, a client of any
such server, and the ``unity`` backend's link that drives a served rig from the lunette model."""

from .client import SeedClient, replay
from .server import RigState, SeedServer, SeedSimulator, frame_camera
from .wire import COMMAND_FLOATS, OP_NAMES, PORT, READ_BYTES, CommandParser, ProtocolError, pack

__all__ = ["COMMAND_FLOATS", "OP_NAMES", "PORT", "READ_BYTES", "CommandParser", "ProtocolError",
           "RigState", "SeedClient", "SeedServer", "SeedSimulator", "frame_camera", "pack", "replay"]
