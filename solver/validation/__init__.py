"""Validation against the paper: its printed numbers and FE cases, the hold-out table, the
FE's angle reading. Imports every layer below figures."""
