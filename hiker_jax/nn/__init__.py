"""Networks only: B-splines, DyT, DyKAN, KAN baselines, MLPs. Knows nothing of RL or MuJoCo."""
