"""The forward run: the step rule rolled out over the remodelling steps (CasADi), its NumPy
reference, tangents and sensitivities, divergence checks, many points at once (batch).
Imports the engine and the model."""
