"""Where training runs: ``device`` auto, cpu or cuda (auto: CUDA when torch sees a GPU)."""

from __future__ import annotations

from typing import Callable

import torch

from ..errors import InputError, param

DEVICES = ("auto", "cpu", "cuda")


def resolve_device(requested: str, cuda_available: Callable[[], bool] | None = None,
                   arg: str | None = None) -> torch.device:
    """The torch device for a ``device`` choice; CUDA asked for where there is none is an InputError.
    ``cuda_available`` defaults to torch's check, looked up at the call (so a test can patch it)."""
    cuda_available = cuda_available or torch.cuda.is_available
    arg = arg or param("device")
    if requested not in DEVICES:
        raise InputError(f"{arg} {requested}: choose one of {', '.join(DEVICES)}")
    if requested == "auto":
        return torch.device("cuda" if cuda_available() else "cpu")
    if requested == "cuda" and not cuda_available():
        raise InputError(f"{arg} cuda: no CUDA device here (torch {torch.__version__} sees none); use {arg} cpu "
                         "or auto")
    return torch.device(requested)
