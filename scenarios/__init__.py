"""Shipped scenario files (YAML), the thesis experiments first; see README.md."""
