"""A client for the yieldsweep sweep service, for notebooks and scripts.

    from yieldsweep_client import Client
    ys = Client("http://127.0.0.1:8080", token=open("data/api.token").read().strip())
    sweep = ys.submit({"base": {"model": "one_site"}, "axes": {"alpha": [0, 0.25, 0.5]}})
    ys.wait(sweep["id"])
    ys.results(sweep["id"])

Standard library only; with pandas installed (`pip install ./clients/python[pandas]`), tables
are DataFrames, else lists of dicts with the same columns and cell types; maps need numpy.
"""

from .client import ApiError, Client

__all__ = ["ApiError", "Client"]
