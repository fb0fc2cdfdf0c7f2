"""The integer-only TravKAN-Lite (``export`` with ``precision`` fixed): ``ops`` (the integer operations and their exact
meaning), ``kernels`` (e^u, 1/v, tanh, sin/cos, silu built from them), ``lower`` (an edge's tree -> integer
features), ``model`` (every layer's Q formats and constants from a lite IR), ``evaluate`` (the integer
model in NumPy: the definition the C and NumPy targets reproduce bit for bit) and ``bound`` (the proved
worst-case |margin_fixed - margin|); docs/fixed-point.md."""
