"""Zenoh router and client configurations (data files; see README.md, "The bus")."""
