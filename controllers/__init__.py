"""Controllers behind one protocol (``base``): PID-PBVS, IBVS, MPC, PPO, PPO's correction on a
classical law (``residual``) and the time-optimal oracle. Importing the package registers each;
``registry.make_controller`` builds one by name, or by a plugin's spec (``registry.py``).
Controllers know the rig's model (``pipealign.envs.rig``) and the sensing library, never the
world or the env."""

from . import ibvs, mpc, oracle, pid_pbvs, ppo, residual  # noqa: F401 - each module registers its class
from .base import REGISTRY, Controller, ControllerConfig
from .registry import controller_class, controller_config, make_controller

__all__ = ["REGISTRY", "Controller", "ControllerConfig", "controller_class", "controller_config",
           "make_controller"]
