"""loopbend's mechanics and optimisation, in packages by layer (lower never imports higher):

- ``engine``: compiled CasADi functions, the build cache, the steps library (no physics);
- ``model``: the case and the physics of wire, bends, bracket, root, PDL, anchorage, beam;
- ``forward``: the rollout over the remodelling steps, its reference and tangents (engine, model);
- ``solves``: inverse, robust, calibration (forward and below);
- ``studies``: grids, bend maps, sweeps (forward and below);
- ``validation``: the paper's numbers and the hold-out (everything below);
- ``figures``: plots (everything below).

``solver.api`` is the one module ``app/`` imports from; ``engine`` and ``model`` are
independent of each other. ``tests/model/test_layers.py`` enforces all of it.
"""
