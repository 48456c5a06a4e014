"""Figures (matplotlib): the simulation plot and the bend map's plot. The top layer."""
