"""The symbolic stage: a trained TravKAN -> TravKAN-Lite -> the lite IR manifest. Start at
``pipeline`` (the steps); ``lite_model`` is what it builds, ``model_arrays`` the KAN it samples,
``sensitivity``/``fit``/``families`` the per-edge fitting, ``refit`` the global refit,
``assemble`` the whole formula and its operation counts, ``explain`` the plots and report."""
