"""Small neural networks: the one MLP builder, and torch's thread setting.

On a 2-core machine torch's intra-op threads cost far more than they give for these
small networks (measured: 85 ms against 6 ms per DDPG step), and one thread makes
training deterministic; :func:`use_fast_cpu` is called by every trainer and by
:func:`dkrc_lib.registry.load`.
"""

from __future__ import annotations

import torch
from torch import nn

from ..config import check_int

__all__ = ["mlp", "one_torch_thread", "use_fast_cpu"]


def mlp(sizes, activation: type[nn.Module] = nn.Tanh, out_activation: nn.Module | None = None) -> nn.Sequential:
    """Linear layers of the given sizes with ``activation`` between them (none after the last,
    unless ``out_activation`` is given).

    Examples
    --------
    >>> mlp([3, 8, 1], nn.ReLU)
    Sequential(
      (0): Linear(in_features=3, out_features=8, bias=True)
      (1): ReLU()
      (2): Linear(in_features=8, out_features=1, bias=True)
    )
    """
    sizes = [check_int("layer size", s) for s in sizes]
    if len(sizes) < 2:
        raise ValueError(f"sizes must be at least two positive integers, got {sizes!r}")
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(activation())
    if out_activation is not None:
        layers.append(out_activation)
    return nn.Sequential(*layers)


def one_torch_thread() -> None:
    """Run torch on one intra-op thread: the networks here are too small for a second thread to
    help, and two processes side by side with two threads each would oversubscribe the cores."""
    if torch.get_num_threads() != 1:
        torch.set_num_threads(1)


def use_fast_cpu() -> None:
    """Run torch on one intra-op thread (fast and deterministic for these networks), with
    subnormal floats flushed to zero.

    Adam's second moments of a long DDPG run drift into subnormal numbers, which the CPU
    handles hundreds of times slower than normal ones: flushing them makes a DDPG update
    1.2 to 1.5 times faster (``benchmarks/bench_ddpg.py``) and changes no result that a
    float32 network can tell apart from zero.
    """
    one_torch_thread()
    torch.set_flush_denormal(True)
