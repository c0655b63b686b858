"""TensorBoard + tqdm for one run (a base module: PPO, the edit search and the edit policy log through it). Tag names are stable (docs/experiments.md lists them; tables read them).

curve/success_rate   success (any step) of training episodes finished since the last log row
curve/held_rate      the same episodes still lifted at their last step
curve/sigma          curriculum noise factor in use
curve/demo_progress  max demo progress (k_max / (T-1)) per finished episode, mean
curve/contact_rate   fraction of steps with thumb + >= 2 fingers on the object, per finished episode, mean
curve/episode_return mean return of finished episodes
train/loss_objective, train/loss_critic, train/loss_entropy, train/entropy, train/kl_approx,
train/clip_fraction, train/grad_norm, train/grad_norm_actor, train/grad_norm_critic, train/explained_variance,
train/minibatch_steps, train/lr, train/log_std, train/frames_per_s, train/env_frames_per_s
reward/<term>        mean per-step value of each reward term in the batch (column <term> of info "reward_terms")
test/<metric>        evaluation results at the end
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Any


class RunLogger:
    """progress_bar: a tqdm bar on a terminal; where stderr is not a terminal (a log file, a SLURM job) one
    plain line per checkpoint instead (`checkpoint`), so a log does not fill with carriage returns."""

    def __init__(self, log_dir: Path, tensorboard: bool = True, progress_bar: bool = True,
                 total: int = 0, initial: int = 0, desc: str = "") -> None:
        self.writer = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(log_dir=str(log_dir), purge_step=initial if initial else None)
        self.bar = None
        self.total, self.desc = int(total), desc
        self._t0, self._initial = time.time(), int(initial)  # for the time left in each checkpoint line
        self.lines = bool(progress_bar) and not sys.stderr.isatty()
        if progress_bar and not self.lines:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, desc=desc, unit="fr", unit_scale=True, dynamic_ncols=True)

    def scalars(self, step: int, values: dict[str, Any]) -> None:
        if self.writer is None:
            return
        for tag, v in values.items():
            try:
                fv = float(v)
            except (TypeError, ValueError):
                continue
            self.writer.add_scalar(tag, fv, step)

    def progress(self, frames: int, postfix: dict[str, Any]) -> None:
        if self.bar is not None:
            self.bar.update(frames)
            self.bar.set_postfix({k: (f"{v:.3g}" if isinstance(v, float) else v) for k, v in postfix.items()}, refresh=False)

    def checkpoint(self, step: int, values: dict[str, Any]) -> None:
        """One line at a checkpoint where no bar is drawn (a log), ending with the time left at this run's pace."""
        if self.lines:
            shown = " ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items())
            done, spent = int(step) - self._initial, time.time() - self._t0
            left = f" left~{(self.total - int(step)) * spent / done / 60:.0f}min" if done > 0 and self.total > step else ""
            print(f"[progress] {self.desc} {step}/{self.total} steps {shown}{left}", flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
        if self.writer is not None:
            self.writer.flush()
            self.writer.close()
