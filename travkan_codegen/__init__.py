"""travkan-codegen: LiDAR traversability KAN (TravKAN) to dependency-free C and NumPy.

``import travkan_codegen as tk`` gives the pipeline (docs/api.md; each name's help has an example):

    tk.simulate(out, scans=10, seed=0)      simulate labelled LiDAR scans into a dataset root
    tk.features(dataset, root, ...)         scans -> FeatureTable (with split: train/val/test)
    tk.feature_shards(dataset, root, out)   the same into a resumable folder of shards
    tk.FeatureTable.load(path) / .save()    the feature-table file (.npz)
    tk.open_table(path)                     a table file or a folder of shards
    tk.train(train, val, config=None)       fit TravKAN or a baseline -> Model
    tk.load(path)                           a saved Model or a Lite manifest, by content
    tk.symbolic(model, data, val=None)      the smallest TravKAN-Lite within the constraint -> Lite
    model.predict_proba(X)                  P(not traversable), P(traversable) per row (torch)
    lite.predict_proba(X), lite.formula()   the NumPy reference; the grouped formula; lite.n_params
    tk.export(model_or_lite, target="c")    write dependency-free C (NAME.c/.h) or NumPy (NAME.py)
    tk.compile(model_or_lite)               the generated C built and loaded through cffi -> Compiled
    tk.verify(model, lite, data)            parity of the generated code -> ParityReport (.ok, .rows)
    tk.InputError                           every refusal; the message names the parameter

The command line (``travkan-codegen VERB``) runs the same functions, its flags named after their
parameters: ``max_auc_drop`` is the flag max-auc-drop.
"""

import sys
import types

__version__ = "0.1.0"

__all__ = ["simulate", "features", "feature_shards", "train", "load", "symbolic", "export", "compile", "verify",
           "FeatureTable", "open_table", "Model", "Lite", "Compiled", "ParityReport", "Training", "ShardFolder",
           "TrainConfig", "PolarGrid", "InputError"]


_API = frozenset(__all__)


class _Package(types.ModuleType):
    """The package module, whose API names load the API on first use (the CLI and every stage module
    import this package without that start-up) and always mean the API: ``tk.symbolic`` and
    ``tk.verify`` are the functions, although stage packages of those names exist (import them by
    their dotted names: ``from travkan_codegen.verify import cffi_build``)."""

    def __getattribute__(self, name: str):
        if name in _API:
            from . import api

            return getattr(api, name)
        return super().__getattribute__(name)

    def __dir__(self) -> list[str]:
        return sorted({*super().__dir__(), *_API})


sys.modules[__name__].__class__ = _Package
