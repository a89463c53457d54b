"""hiker-jax: HIKER (dual-chain hierarchical RL with DyKAN actor-critics) in JAX and MJX."""

__version__ = "0.1.0"
