"""The work routes and the command line call: a validated request in, an answer out.

One module per job (``beam``, ``simulate``, ``loop``, ``optimise``, ``plot``); ``jobs`` is the
table the solver pool's workers run. Nothing here imports a router or FastAPI.
"""
