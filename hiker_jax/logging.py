"""Run logging: tqdm progress bar (env steps/s, ETA), TensorBoard scalars, a CSV per run,
and a PNG of the reward curves at the end. Only process 0 writes (multi-host runs)."""
from __future__ import annotations

import csv
import math
import os
import time

import jax


class RunLogger:
    def __init__(self, run_dir: str, total_steps: int, initial_steps: int = 0, progress: bool = True):
        self.run_dir = run_dir
        self.enabled = jax.process_index() == 0
        self.csv_path = os.path.join(run_dir, "metrics.csv")
        self._writer = None
        self._csv_file = None
        self._csv_writer = None
        self._columns = None
        self._bar = None
        self._last_time = time.perf_counter()
        self._last_steps = initial_steps
        if not self.enabled:
            return
        from tensorboardX import SummaryWriter

        self._writer = SummaryWriter(os.path.join(run_dir, "tensorboard"))
        if progress:
            from tqdm import tqdm

            self._bar = tqdm(
                total=total_steps, initial=initial_steps, unit="step", unit_scale=True,
                dynamic_ncols=True, desc="env steps",
            )

    def advance(self, env_steps: int) -> None:
        if self._bar is not None:
            self._bar.update(env_steps - self._bar.n)

    def log(self, env_steps: int, scalars: dict[str, float]) -> None:
        """Write one row (TensorBoard + CSV) at env_steps; also shows steps/s."""
        if not self.enabled:
            return
        now = time.perf_counter()
        rate = (env_steps - self._last_steps) / max(now - self._last_time, 1e-9)
        self._last_time, self._last_steps = now, env_steps
        row = {"env_steps": env_steps, "steps_per_second": rate, **scalars}
        for key, value in row.items():
            if key != "env_steps" and isinstance(value, (int, float)) and math.isfinite(value):
                self._writer.add_scalar(key, value, env_steps)
        self._write_csv(row)
        if self._bar is not None:
            self.advance(env_steps)
            shown = {k.split("/")[0]: f"{row[k]:.3g}" for k in ("reward/mean", "success/mean", "loss")
                     if k in row and math.isfinite(row[k])}
            self._bar.set_postfix(shown, refresh=False)

    def _write_csv(self, row: dict) -> None:
        if self._csv_writer is None:
            exists = os.path.exists(self.csv_path) and os.path.getsize(self.csv_path) > 0
            if exists:  # resumed run: keep the first run's columns
                with open(self.csv_path, newline="") as f:
                    self._columns = next(csv.reader(f))
            else:
                self._columns = list(row)
            self._csv_file = open(self.csv_path, "a", newline="")
            self._csv_writer = csv.DictWriter(self._csv_file, self._columns, extrasaction="ignore")
            if not exists:
                self._csv_writer.writeheader()
        self._csv_writer.writerow({k: _csv_value(row.get(k, "")) for k in self._columns})
        self._csv_file.flush()

    def message(self, text: str) -> None:
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.write(text)
        else:
            print(text, flush=True)

    def close(self) -> None:
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.close()
        if self._writer is not None:
            self._writer.close()
        if self._csv_file is not None:
            self._csv_file.close()
        if os.path.exists(self.csv_path):  # Fig. 4 style: extrinsic return per subtask
            from hiker_jax import plots

            plots.plot_reward_curves(self.csv_path, os.path.join(self.run_dir, "reward_curves.png"))


def _csv_value(value):
    """NaN (nothing measured in the interval) is written as an empty cell."""
    if isinstance(value, float) and math.isnan(value):
        return ""
    return value

