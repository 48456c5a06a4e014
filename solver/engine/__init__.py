"""The compiled engine: CasADi functions built to C and cached (jit, build cache, background
builds, the compiler process), the steps library and its lane copies. Knows nothing of
orthodontics; imports no other layer."""
