"""Running mean/std observation normaliser (saved in checkpoints through its buffers)."""

from __future__ import annotations

import torch
from torch import nn


class RunningNorm(nn.Module):
    """y = clip((x - mean) / sqrt(var + eps), -clip, clip); stats updated only by `update()`.

    The trainer calls `update()` after the PPO epochs of an iteration, so the statistics used
    while collecting a batch and while optimising on it are the same (log-prob ratios stay exact).
    """

    def __init__(self, dim: int, clip: float = 10.0, eps: float = 1e-8, enabled: bool = True) -> None:
        super().__init__()
        self.register_buffer("mean", torch.zeros(dim))
        self.register_buffer("var", torch.ones(dim))
        self.register_buffer("count", torch.tensor(0.0, dtype=torch.float64))
        self.clip = float(clip)
        self.eps = float(eps)
        self.enabled = bool(enabled)

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        if not self.enabled:
            return
        x = x.reshape(-1, self.mean.numel()).to(self.mean)
        n = x.shape[0]
        if n == 0:
            return
        b_mean = x.mean(0)
        b_var = x.var(0, unbiased=False)
        tot = self.count + n
        delta = b_mean - self.mean
        new_mean = self.mean + delta * (n / tot).float()
        m_a = self.var * self.count.float()
        m_b = b_var * n
        m2 = m_a + m_b + delta.pow(2) * (self.count * n / tot).float()
        self.mean.copy_(new_mean)
        self.var.copy_(m2 / tot.float())
        self.count.copy_(tot)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.enabled or self.count.item() == 0:
            return x
        return ((x - self.mean) / torch.sqrt(self.var + self.eps)).clamp(-self.clip, self.clip)
