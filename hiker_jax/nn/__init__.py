"""Networks only: B-splines, DyT, DyKAN, KAN baselines, MLPs. Knows nothing of RL or MuJoCo.

Pick a network by name with ``hiker_jax.nn.build(name, features_out, **overrides)``
(see ``hiker_jax.nn.registry``). Only ``variables["params"]`` is trainable; other
collections (``grid``) are state updated by ``Network.update``.
"""

from hiker_jax.nn.registry import NAMES, Network, build

__all__ = ["NAMES", "Network", "build"]
