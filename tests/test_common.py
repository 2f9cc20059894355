"""Helpers the baselines share (baselines/common.py)."""

from __future__ import annotations

import torch

from baselines.common import draw_indices


def test_draw_indices_tiles_a_small_set_evenly():
    generator = torch.Generator().manual_seed(0)
    index = draw_indices(10, 25, generator)
    counts = torch.bincount(index, minlength=10)
    assert len(index) == 25 and counts.min() >= 2 and counts.max() <= 3
    assert len(set(draw_indices(100, 30, generator).tolist())) == 30
