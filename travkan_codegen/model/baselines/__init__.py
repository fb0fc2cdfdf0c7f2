"""The baselines beside TravKAN, on the same feature tables: MLP, MLP++, Transformer, P-SVM, XGBoost.

One module per family (``mlp``, ``transformer``, ``psvm``, ``xgb``), the normaliser the torch
families share with TravKAN (``common``) and their trainers (``training.BASELINES``). Which
families exist, and how each is saved, loaded and scored, is model-wide: ``model.registry``,
``model.files`` and ``model.scores``.
"""
