"""The ``unity`` backend's world: a rig served by a simulator speaking the seed's protocol.

The server's rig is minus the pipe's centre (``server``'s docstring). The lunette model decides
each step's motion, sent as one move per axis (m/s for one frame time); a jump of the
scenario's disturbance is sent as an absolute position; the truth is the position the server
reports (op 2).
"""

from __future__ import annotations

import numpy as np

from ..world.world import World
from .client import SeedClient


class ServedWorld(World):
    def __init__(self, client: SeedClient, frame_time_s: float, **world):
        super().__init__(**world)
        self.client, self.frame_time_s = client, frame_time_s

    def _started(self) -> None:
        self.client.connect()  # a fresh connection: the server's frame count starts at 0
        self.client.send(4, 1.0)
        self.client.send(3, 0.0)
        self._set(self.true_centre_mm())

    def _set(self, centre: np.ndarray) -> None:
        self.client.send(5, -float(centre[0]), -float(centre[1]), 0.0)
        self._sent_disturbance = self.scenario.disturbance_mm(self.t)

    def _moved(self, lunette_before: np.ndarray) -> None:
        d = self.scenario.disturbance_mm(self.t)
        if np.any(d != self._sent_disturbance):
            self._set(self.true_centre_mm())
            return
        move = (self.lunette.output - lunette_before) / (1000.0 * self.frame_time_s)
        self.client.send(7, -float(move[0]))
        self.client.send(6, -float(move[1]))

    def _centre(self, disturbance: np.ndarray) -> np.ndarray:
        x, y, _ = self.client.position()
        return -np.array([x, y], float)
