"""Who may do what: the operator session (auth), the tokens a connection carries (callers) and
which browser session holds which robot (seats).

Below the routes and namespaces that consult it and above the bus; it reads no application key.
"""
