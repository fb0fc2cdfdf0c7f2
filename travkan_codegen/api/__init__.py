"""The package face: the pipeline as functions and small objects (``import travkan_codegen as tk``).

What every CLI verb runs: the verbs parse flags, call these and print. The names are the package's
``__all__`` (travkan_codegen/__init__.py loads them from here on first use; every import below is
one of them); docs/api.md lists them, written from the docstrings by scripts/api_doc.py.
"""
# ruff: noqa: F401

from .. import __all__
from ..data.grid import PolarGrid
from ..data.shards import open_table
from ..data.table import FeatureTable
from ..errors import InputError
from ..model.training import TrainConfig
from .code import ParityReport, compile, export, load, verify
from .objects import Compiled, Lite, Model, Training
from .pipeline import ShardFolder, feature_shards, features, simulate, symbolic, train
