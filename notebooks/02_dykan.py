# %% [markdown]
# # DyKAN: B-splines, edge functions, DyT bounds, grid growth, low-rank factors
#
# HIKER's DyKAN layer (paper sections III-B, III-C, Algorithm 1) maps q inputs to p
# outputs through q x p learnable B-spline edge functions on one uniform grid of step
# lambda, plus a frozen residual base branch, after a DyT that bounds each input:
#
#     y = DyT(x) = gamma * tanh(alpha * x) + beta
#     out_p = sum_q [ W[q, p] silu(y_q) + sum_j C[q, p, j] B_j(y_q) ],  C = A B  (rank r)
#
# The grid follows DyT's bounds and grows without moving a single existing basis function.
# The trained networks below are the shipped skill 1's actor
# (`hiker_jax/checkpoints/hiker/skill1`); the growth demonstration uses a fresh layer.

# %%
import os

if os.path.basename(os.getcwd()) == "notebooks" and os.path.isdir("../hiker_jax"):
    os.chdir("..")  # Jupyter starts in notebooks/; paths are from the root
SMALL = os.environ.get("HIKER_NB_SMALL") == "1"  # nothing here is slow; kept for symmetry
FIGURES = os.environ.get("HIKER_FIGURES", "docs/figures")
SKILL = "hiker_jax/checkpoints/hiker/skill1"
EDGES = 8  # edge functions shown: the ones whose spline varies most
POINTS = 200 if SMALL else 400  # evaluation points per curve

# %%
import jax
import jax.numpy as jnp
import numpy as np

from envs.lab import OBS_LAYOUT, OBS_SIZE
from hiker_jax import analysis, plots, policy_io
from hiker_jax.nn import dykan
from hiker_jax.nn.bspline import bspline_basis
from hiker_jax.nn.dyt import DyT

# %% [markdown]
# ## Uniform B-splines
# Basis j of order k lives on the knots grid_start + (j + i) * lambda, i = 0..k+1; on a
# uniform grid they are shifted copies of one another and sum to one inside the grid.
# Here: the grid of the actor's first layer, its active window only.

# %%
policy = policy_io.load_policy(SKILL)
variables = {"params": policy.actor_params, **policy.actor_state}
layers = analysis.dykan_layers(variables)
name, params0, grid0 = layers[0]
lo, hi = analysis.window(grid0)
order, step = int(grid0["order"]), float(grid0["grid_step"])
x = np.linspace(lo - 2 * step, hi + 2 * step, POINTS)
basis = np.asarray(bspline_basis(x, grid0["grid_start"], grid0["grid_step"], params0["B"].shape[-1], order))
active = basis[:, int(grid0["lo"]):int(grid0["hi"])]
fig = plots.plot_basis(x, active, f"{name}: its {active.shape[1]} active B-splines of order {order}, "
                                  f"grid step {step:g}, window [{lo:.2f}, {hi:.2f}]")
plots.show(fig, f"{FIGURES}/dykan_basis.png", colors=64)  # line plots: 64 colours keep them sharp, smaller

# %% [markdown]
# ## DyT bounds and the grids of the trained actor
# Each layer's DyT bounds its inputs per channel by [-|gamma| + beta, |gamma| + beta];
# Algorithm 1 grows the layer's grid window to cover the widest bounds (never shrinking).
# Blue: each channel's range; dotted: the layer's bounds; orange: the active grid window.

# %%
bounds = []
for layer_name, params, grid in layers:
    lower, upper = analysis.dyt_ranges(params)
    g_lo, g_hi = analysis.window(grid)
    bounds.append(dict(name=f"{layer_name} ({params['A'].shape[0]} -> {params['A'].shape[1]})", lower=lower,
                       upper=upper, grid_lower=g_lo, grid_upper=g_hi))
    print(f"{layer_name}: DyT bounds [{lower.min():.3f}, {upper.max():.3f}], grid window [{g_lo:.3f}, {g_hi:.3f}], "
          f"{int(grid['hi'] - grid['lo'])} of {params['B'].shape[-1]} basis functions active, "
          f"saturated = {int(grid['saturated'])}")
fig = plots.plot_dyt_bounds(bounds)
plots.show(fig, f"{FIGURES}/dykan_dyt_bounds.png")

# %% [markdown]
# ## One layer's edge functions
# The first layer has one edge function per (entry of S, hidden unit): its spline part
# sum_j C[q, p, j] B_j(y) and its frozen base part W[q, p] silu(y), as functions of the
# DyT output y over the grid window. Shaded: the range DyT lets that input reach. Shown:
# the edges whose spline varies most inside that range. All edges mix the same r spline
# components (the low-rank factors, next section), which is why they share features.

# %%
y = np.linspace(lo, hi, POINTS)
spline, base = analysis.edge_functions(params0, grid0, y, policy.agent.actor.module.base_activation)
lower, upper = analysis.dyt_ranges(params0)
q, p = spline.shape[:2]
reachable = (y[None, :] >= lower[:, None]) & (y[None, :] <= upper[:, None])  # (q, X)
used = np.where(reachable[:, None, :], spline, np.nan)
top = np.argsort(-np.nan_to_num(np.nanstd(used, -1)).reshape(-1))[:EDGES]
names = analysis.obs_names(OBS_LAYOUT, OBS_SIZE)
edges = [(int(k) // p, int(k) % p) for k in top]
fig = plots.plot_edge_functions(y, np.stack([spline[i, j] for i, j in edges]), np.stack([base[i, j] for i, j in edges]),
                                [f"S[{names[i]}] -> h{j}" for i, j in edges],
                                reach=np.stack([(lower[i], upper[i]) for i, _ in edges]))
plots.show(fig, f"{FIGURES}/dykan_edges.png", colors=64)

# %% [markdown]
# ## The low-rank factors
# C[q, p, :] = sum_r A[q, p, r] B[r, :]: every edge of the layer is a mix, by A, of r
# spline components b_r(y) = sum_j B[r, j] B_j(y). The layer stores q p r + r J numbers
# instead of q p J, and C has rank r (its singular values beyond r are zero).

# %%
components, a_tensor, singular = analysis.low_rank(params0, grid0, y)
r, j = components.shape[0], params0["B"].shape[-1]
print(f"{name}: q = {q}, p = {p}, r = {r}, J = {j}: {q * p * r + r * j} numbers instead of {q * p * j}")
print("singular values of C:", np.array2string(singular[: r + 2], precision=4))
fig = plots.plot_low_rank(y, components, a_tensor, singular[: min(len(singular), 3 * r)])
plots.show(fig, f"{FIGURES}/dykan_low_rank.png", colors=64)

# %% [markdown]
# ## Growth leaves the learned function where it was
# A fresh 1 -> 1 layer with a random spline; then DyT's range is widened (as training
# would, through gamma) and Algorithm 1 (`update_grid`) activates new basis functions on
# both sides. New columns of B start at exactly zero and the knots never move, so the
# layer computes the same function wherever DyT's output stays inside the old range.

# %%
layer = dykan.DyKANLayer(features=1, grid_step=0.1, grid_range=(-1.0, 1.0), max_basis=48, rank=2)
fresh = layer.init(jax.random.PRNGKey(0), jnp.zeros((1, 1)))
apply = jax.jit(layer.apply)
params = jax.tree_util.tree_map(lambda v: v, fresh["params"])
params["dyt"]["gamma"] = params["dyt"]["gamma"] * 1.6  # DyT now reaches past the grid
widened = {"params": params, "grid": fresh["grid"]}
grown = dykan.update_grid(widened, step=jnp.int32(1))
print("active basis functions before:", int(fresh["grid"]["hi"] - fresh["grid"]["lo"]),
      "after:", int(grown["grid"]["hi"] - grown["grid"]["lo"]))
xs = jnp.linspace(-3, 3, POINTS)[:, None]
before, after = apply(widened, xs), apply(grown, xs)
old, new = analysis.window(fresh["grid"]), analysis.window(grown["grid"])
dyt_out = np.asarray(DyT().apply({"params": params["dyt"]}, xs))[:, 0]
inside = (dyt_out >= old[0]) & (dyt_out <= old[1])
print("max |after - before| where DyT's output is inside the old range:",
      float(np.max(np.abs(np.asarray(after - before))[inside])))
fig = plots.plot_growth(np.asarray(xs[:, 0]), np.asarray(before[:, 0]), np.asarray(after[:, 0]),
                        (float(xs[inside, 0].min()), float(xs[inside, 0].max())), old, new)
plots.show(fig, f"{FIGURES}/dykan_growth.png")

# %% [markdown]
# ## No recompilation
# The grid window is data (integer state), not a shape: `apply` was traced once for both
# the old and the grown layer.

# %%
print("compiled versions of apply:", apply._cache_size())
