"""Parity of the generated code: the one cffi builder, the C/NumPy model vs torch, the C feature extractor vs NumPy."""
