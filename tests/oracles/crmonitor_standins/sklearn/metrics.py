"""Stand-in for sklearn.metrics (see ../README.md)."""


def mean_squared_error(*_args, **_kwargs):
    raise RuntimeError("sklearn stand-in: mean_squared_error is not available")
