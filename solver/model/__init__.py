"""The physical model: the case, the wire section and its flexibility, the bends, the
bracket, the root and its PDL, the anchorage, beam theory, and the parameter vector a case
becomes. Imports no other layer (NumPy, SciPy, CasADi and pydantic only)."""
