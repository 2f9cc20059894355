"""`lwail demo`: its numbers do not hang on the thread count."""

from __future__ import annotations

from pathlib import Path

import torch

from lwail.config import LWAILConfig, scaled
from lwail.demo import torch_threads
from lwail.encoders import train_task_encoder
from lwail.paths import data_home
from lwail.tasks import get_task

ICVF_STEPS = 10
"""Each step runs every matrix product of the ICVF update, so a rounding that hangs on the
threads shows from the first; two threads on two busy cores take seconds a step."""


def test_an_icvf_is_the_same_on_one_thread_as_on_two(tmp_path: Path) -> None:
    """The demo's ICVF (its network and batch) trained with 1 and with 2 torch threads: the
    same saved weights and metadata, bit for bit, but for the wall time."""
    icvf = scaled(LWAILConfig(task="hopper"), "demo").icvf
    saved = {}
    with data_home(tmp_path):
        for threads in (1, 2):
            path = tmp_path / f"icvf-{threads}-threads.pt"
            with torch_threads(threads):
                assert torch.get_num_threads() == threads
                train_task_encoder(get_task("hopper"), ICVF_STEPS, 3000, icvf, path)
            saved[threads] = torch.load(path, weights_only=True)
    one, two = saved[1], saved[2]
    assert one["state_dict"].keys() == two["state_dict"].keys()
    for name, weights in one["state_dict"].items():
        assert weights.numpy().tobytes() == two["state_dict"][name].numpy().tobytes(), name
    del one["metadata"]["wall_time_s"], two["metadata"]["wall_time_s"]
    assert {**one, "state_dict": None} == {**two, "state_dict": None}
