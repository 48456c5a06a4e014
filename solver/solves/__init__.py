"""Solves on the forward run: the inverse (optimal bends), the robust inverse, calibration
and its catalogue of fit parameters, the bends' sensitivities. Imports forward, model and
engine."""
