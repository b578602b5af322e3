"""Registries: the one place controllers (and terrains) are listed by name.

The lowest layer beside repro.config: it imports no other part of repro at module level, so the
schema can validate names against it; built-in entries are imported on first use.
"""
