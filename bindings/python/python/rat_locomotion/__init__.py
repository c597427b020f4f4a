"""rat_locomotion: the rat-robot locomotion library (Rust) from Python.

Importing the package registers the Gymnasium env ``RatLocomotion-v0``::

    import gymnasium, rat_locomotion
    env = gymnasium.make("RatLocomotion-v0", engine="rapier", terrain="planks", seed=0)

- :class:`RatLocomotionEnv` (``env.py``): one Rust env (hierarchical ``Box(0, 1, (4,))`` or joint
  ``Box(-1, 1, (8,))`` actions; ``action_scale="authors"`` takes hierarchical actions in
  ``[-1, 1]`` mapped by ``(x + 1) / 2`` as the authors' agents act);
- :class:`RatLocomotionVectorEnv` (``vector.py``): K Rust envs on K Rust threads, Gymnasium 1.x
  next-step autoreset;
- ``library.py``: :class:`Policy`, :func:`train`, :func:`evaluate`, :func:`transfer`;
- ``sweep.py``: ``python -m rat_locomotion.sweep`` runs training and transfer cells as Ray tasks.

Engines: ``rapier`` (pure Rust), ``mujoco`` (the ``mujoco`` wheel's library, found through the
extension's RUNPATH ``$ORIGIN/../mujoco``), ``pybullet`` (in this interpreter for one env, in
worker processes for vector envs).
"""

import os as _os
import sys as _sys

_here = _os.path.dirname(_os.path.abspath(__file__))
# The PyBullet engine finds the venv through RAT_VENV (else the one of the workspace it was built
# in) and its worker processes through RAT_PYBULLET_WORKER: point both at this installation.
if "RAT_VENV" not in _os.environ and _os.path.isfile(_os.path.join(_sys.prefix, "pyvenv.cfg")):
    _os.environ["RAT_VENV"] = _sys.prefix
_worker = _os.path.join(_here, "rat-pybullet-worker")
if "RAT_PYBULLET_WORKER" not in _os.environ and _os.path.isfile(_worker):
    _os.environ["RAT_PYBULLET_WORKER"] = _worker

from . import _native  # noqa: E402
from ._native import RatError, engines, next_seed, terrains  # noqa: E402
from .env import RatLocomotionEnv  # noqa: E402
from .library import Policy, evaluate, train, transfer  # noqa: E402
from .vector import RatLocomotionVectorEnv  # noqa: E402

ENV_ID = "RatLocomotion-v0"


def _register() -> None:
    import gymnasium

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point="rat_locomotion.env:RatLocomotionEnv",
            vector_entry_point="rat_locomotion.vector:RatLocomotionVectorEnv",
            # The Rust env truncates at its spec's episode length itself.
            max_episode_steps=None,
        )


_register()

__all__ = [
    "ENV_ID",
    "Policy",
    "RatError",
    "RatLocomotionEnv",
    "RatLocomotionVectorEnv",
    "engines",
    "evaluate",
    "next_seed",
    "terrains",
    "train",
    "transfer",
]
