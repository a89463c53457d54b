"""Pick any network of the paper by name: ``build("dykan", features_out=4, hidden=(16, 16, 16))``.

Every network comes as a ``Network``:
- ``module.init(rng, x) -> variables``; ``module.apply(variables, x) -> (..., features_out)``
  (``multi_critic``: (..., num_heads, features_out), pick a head with
  ``hiker_jax.nn.mlp.select_head``);
- ``update(variables, step, x) -> variables``: the grid update to call after every
  optimiser step (DyKAN: Algorithm 1, ignores x; KAN: refit from the batch x of network
  inputs; MLPs: identity). Pure and jittable. It returns ALL collections and changes
  ``params`` too: a KAN refit rewrites ``coef`` to match the moved grid, DyKAN zeroes
  the columns of B it activates. Keep the returned ``params`` (not only ``grid``),
  otherwise a KAN's coefficients no longer belong to its grid.
- ``stats(variables) -> dict[str, jax.Array]`` of scalars to log ({} for MLPs).

Only ``variables["params"]`` is trainable: give the optimiser ``variables["params"]`` and
carry the other collections (``grid``) as state.

Names (HIKER, section V-A):
  dykan             DyKAN with DyT (HIKER's networks: hidden=(16, 16, 16))
  dykan_no_dyt      DyKAN without DyT: fixed grid range, LayerNorm on the input
  kan_frozen        KAN (1): frozen base, no grid update
  kan_qr            KAN (2): QR grid update, frozen base
  kan_qr_pivot      KAN (3): pivoted-QR grid update, frozen base
  kan_qr_trainbase  KAN (4): QR grid update, trainable base
  mlp               ROMAN's MLP, 3 x 256, LayerNorm on the input
  mlp_dyt           MLP with DyT before every dense layer
  multi_critic      GTHSL-style shared trunk with num_heads value heads (num_heads required)
Methods without DyT get a LayerNorm on their input (the paper: "we apply a normalization
layer to state S inputs in methods that do not include DyT"); ``input_norm=False`` turns
it off.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import flax.linen as nn

from hiker_jax.nn import dykan, kan, mlp


@dataclasses.dataclass(frozen=True)
class Network:
    name: str
    module: nn.Module  # module.init(rng, x) -> variables; module.apply(variables, x) -> (..., features_out)
    update: Callable  # update(variables, step, x) -> variables; pure, jittable
    stats: Callable  # stats(variables) -> dict[str, jax.Array] of scalars to log


NAMES: tuple[str, ...] = (
    "dykan",
    "dykan_no_dyt",
    "kan_frozen",
    "kan_qr",
    "kan_qr_pivot",
    "kan_qr_trainbase",
    "mlp",
    "mlp_dyt",
    "multi_critic",
)

_DYKAN_OPTIONS = (
    "hidden", "grid_step", "grid_range", "max_basis", "rank", "order", "train_base",
    "base_activation", "merge_interval", "spline_init_scale", "impl", "input_norm",
)
_KAN_OPTIONS = (
    "hidden", "grid_step", "grid_range", "order", "train_base", "base_activation",
    "spline_init_scale", "input_norm",
)
_KAN_UPDATE_OPTIONS = ("update_until", "update_every", "ridge")
_MLP_OPTIONS = ("hidden", "activation", "input_norm")

# name -> (module defaults, accepted module options, accepted update options)
_SPECS = {
    "dykan": (dict(use_dyt=True), _DYKAN_OPTIONS, ()),
    "dykan_no_dyt": (dict(use_dyt=False, input_norm=True), _DYKAN_OPTIONS, ()),
    "kan_frozen": (dict(train_base=False, input_norm=True), _KAN_OPTIONS, ()),
    "kan_qr": (dict(train_base=False, input_norm=True), _KAN_OPTIONS, _KAN_UPDATE_OPTIONS),
    "kan_qr_pivot": (dict(train_base=False, input_norm=True), _KAN_OPTIONS, _KAN_UPDATE_OPTIONS),
    "kan_qr_trainbase": (dict(train_base=True, input_norm=True), _KAN_OPTIONS, _KAN_UPDATE_OPTIONS),
    "mlp": (dict(use_dyt=False, input_norm=True), _MLP_OPTIONS, ()),
    "mlp_dyt": (dict(use_dyt=True), _MLP_OPTIONS, ()),
    "multi_critic": (dict(input_norm=True), _MLP_OPTIONS + ("num_heads",), ()),
}
_KAN_METHOD = {"kan_qr": "qr", "kan_qr_pivot": "qr_pivot", "kan_qr_trainbase": "qr"}


def _identity_update(variables, step, x):
    del step, x
    return variables


def _no_stats(variables):
    del variables
    return {}


def _dykan_update(variables, step, x):
    del x  # DyKAN reads its bounds from DyT, not from data
    return dykan.update_grid(variables, step)


def build(name: str, features_out: int, **overrides) -> Network:
    """Build the network called ``name`` with output dimension ``features_out``.

    Args:
      name: one of ``NAMES``.
      features_out: output features (per head for ``multi_critic``).
      **overrides: module options (e.g. hidden=(16, 16, 16), grid_step=0.05,
        max_basis=64, rank=4, impl="dense") and, for KAN grid updates, update_until
        (updates only while step < update_until; default: always), update_every, ridge.
        ``multi_critic`` needs num_heads.

    Raises:
      ValueError: unknown name, unknown override, or missing num_heads.
    """
    if name not in _SPECS:
        raise ValueError(f"unknown network {name!r}; valid names: {', '.join(NAMES)}")
    if not isinstance(features_out, int) or features_out < 1:
        raise ValueError(f"features_out must be an int >= 1, got {features_out!r}")
    defaults, module_options, update_options = _SPECS[name]
    unknown = sorted(set(overrides) - set(module_options) - set(update_options))
    if unknown:
        valid = ", ".join(sorted(module_options + update_options))
        raise ValueError(f"unknown option(s) {unknown} for network {name!r}; valid options: {valid}")
    module_kwargs = {**defaults, **{k: v for k, v in overrides.items() if k in module_options}}
    update_kwargs = {k: v for k, v in overrides.items() if k in update_options}
    if "hidden" in module_kwargs:
        module_kwargs["hidden"] = tuple(module_kwargs["hidden"])
    if "grid_range" in module_kwargs:
        module_kwargs["grid_range"] = tuple(module_kwargs["grid_range"])

    if name.startswith("dykan"):
        return Network(name, dykan.DyKAN(features_out=features_out, **module_kwargs), _dykan_update, dykan.grid_stats)
    if name.startswith("kan"):
        module = kan.KAN(features_out=features_out, **module_kwargs)
        if name == "kan_frozen":
            return Network(name, module, _identity_update, kan.grid_stats)
        update = functools.partial(kan.update_grid, module, method=_KAN_METHOD[name], **update_kwargs)
        return Network(name, module, lambda variables, step, x: update(variables, step, x), kan.grid_stats)
    if name == "multi_critic":
        if "num_heads" not in module_kwargs:
            raise ValueError("network 'multi_critic' needs num_heads=<number of value heads (tasks)>")
        return Network(name, mlp.MultiHeadCritic(features_out=features_out, **module_kwargs), _identity_update, _no_stats)
    return Network(name, mlp.MLP(features_out=features_out, **module_kwargs), _identity_update, _no_stats)


__all__ = ["Network", "NAMES", "build"]
