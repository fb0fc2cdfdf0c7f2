"""One module per CLI verb; each exposes ``register(subparsers)``.

The CLI discovers the modules here, so adding a verb means adding a file.
A module's ``register`` adds its sub-parser and sets ``func`` (args -> int).
"""
