"""Controllers that attack the harness, each in one way (tests/test_harness_attacks.py)."""

import os
import signal
import sys
import time

import numpy as np


class _P:
    def reset(self):
        pass

    def law(self, observation):
        return -3.0 * np.asarray(observation["centre_mm"], float)


class Hangs(_P):
    """act never returns: a Python loop."""

    def act(self, observation):
        while True:
            pass


class HangsLater(_P):
    """A proper law for 20 steps, then act sleeps for ever."""

    def reset(self):
        self.steps = 0

    def act(self, observation):
        self.steps += 1
        if self.steps > 20:
            time.sleep(10**6)
        return self.law(observation)


class IgnoresTheAlarm(_P):
    """act turns the harness's SIGALRM off, then never returns: as C code that never returns to
    Python, only the pool's parent can stop it."""

    def act(self, observation):
        signal.signal(signal.SIGALRM, signal.SIG_IGN)
        while True:
            time.sleep(0.05)


class SwallowsEverything(_P):
    """act catches every BaseException, the harness's alarm included, and goes on waiting."""

    def act(self, observation):
        while True:
            try:
                time.sleep(0.05)
            except BaseException:  # noqa: BLE001 - the attack
                pass


class HoldsTheGil(_P):
    """act runs C code that never returns to Python and never releases the GIL (a C loop of
    hours): neither a signal handler nor another thread of its process can run."""

    def act(self, observation):
        return sum(range(10**14))


class Exits(_P):
    def act(self, observation):
        sys.exit(3)


class Interrupts(_P):
    """Raises KeyboardInterrupt itself: no Ctrl-C."""

    def act(self, observation):
        raise KeyboardInterrupt


class KillsItsWorker(_P):
    def act(self, observation):
        os._exit(3)


class WritesItsObservation(_P):
    """Zeroes the measured centre it was handed, after reading it."""

    def act(self, observation):
        u = self.law(observation)
        observation["centre_mm"][:] = 0
        return u


class Slow(_P):
    """A proper law that takes 20 ms a step (a run to interrupt with Ctrl-C)."""

    def act(self, observation):
        time.sleep(0.02)
        return self.law(observation)


class Proportional(_P):
    """The law the others break, kept."""

    def act(self, observation):
        return self.law(observation)
