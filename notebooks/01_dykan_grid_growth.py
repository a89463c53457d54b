# %% [markdown]
# # DyKAN: a grid that grows without forgetting
#
# HIKER's DyKAN layer (paper section III-B, III-C, Algorithm 1) keeps a fixed grid step
# lambda and grows the number of B-spline basis functions when DyT's output range grows.
# The coefficient buffer B has a static number of columns; only an integer window of
# active columns changes, so nothing recompiles and existing basis functions never move.
# This notebook shows the three properties the tests check: the basis, the growth, and
# that growth leaves the learned function unchanged where it was defined.

# %%
import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

from hiker_jax.nn import dykan
from hiker_jax.nn.bspline import bspline_basis

# %% [markdown]
# ## Uniform cubic B-splines
# Basis j lives on the knots grid_start + (j + i) * grid_step, i = 0..4.

# %%
x = jnp.linspace(-1.2, 1.2, 600)
basis = bspline_basis(x, grid_start=-1.3, grid_step=0.2, num_basis=12, order=3)
fig, ax = plt.subplots(figsize=(7, 2.6))
ax.plot(x, basis)
ax.plot(x, basis.sum(-1), "k--", label="sum")
ax.set(xlabel="x", title="cubic B-spline basis, grid step 0.2")
ax.legend()
plt.show()

# %% [markdown]
# ## One DyKAN layer, before and after its grid grows
# We build a 1 -> 1 layer, give it a random spline, then make DyT's output range wider
# (as training would, through gamma and beta) and run Algorithm 1 (`update_grid`).

# %%
layer = dykan.DyKANLayer(features=1, grid_step=0.1, grid_range=(-1.0, 1.0), max_basis=48, rank=2)
variables = layer.init(jax.random.PRNGKey(0), jnp.zeros((1, 1)))
apply = jax.jit(layer.apply)
print({k: int(v) for k, v in variables["grid"].items() if v.dtype == jnp.int32})

# %%
params = jax.tree_util.tree_map(lambda v: v, variables["params"])
params["dyt"]["gamma"] = params["dyt"]["gamma"] * 1.6  # DyT now reaches +-1.6
grown = dykan.update_grid({"params": params, "grid": variables["grid"]}, step=jnp.int32(1))
print("active basis before:", int(variables["grid"]["hi"] - variables["grid"]["lo"]),
      "after:", int(grown["grid"]["hi"] - grown["grid"]["lo"]))
print("pending upper / lower:", int(grown["grid"]["hi"] - grown["grid"]["merged_hi"]),
      int(grown["grid"]["merged_lo"] - grown["grid"]["lo"]))

# %% [markdown]
# The newly activated columns of B are exactly zero, so the layer computes the same
# function on the old range. We compare the layer with the widened DyT before and after
# the growth: identical inside the old grid range, and only the grown layer has spline
# support outside it.

# %%
xs = jnp.linspace(-3, 3, 400)[:, None]
before = apply({"params": params, "grid": variables["grid"]}, xs)
after = apply(grown, xs)
y = 1.6 * jnp.tanh(params["dyt"]["alpha"] * xs[:, 0]) + params["dyt"]["beta"][0]  # DyT output
inside = np.asarray(jnp.abs(y) <= 1.0)
print("max |after - before| where DyT output is inside the old range:",
      float(jnp.max(jnp.abs(after - before)[inside])))
fig, ax = plt.subplots(figsize=(7, 2.6))
ax.plot(xs[:, 0], before[:, 0], label="before growth")
ax.plot(xs[:, 0], after[:, 0], "--", label="after growth")
ax.set(xlabel="layer input", title="same function where it was defined")
ax.legend()
plt.show()

# %% [markdown]
# ## No recompilation
# `apply` was jitted once; the grid window is data, so it was traced once for both calls.

# %%
print("compiled versions of apply:", apply._cache_size())
