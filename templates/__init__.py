"""Jinja2 templates for every generated line of C and NumPy (packaged as travkan_codegen.templates)."""
