"""Stand-in for gpytorch: only what crmonitor.mpr.learning touches while it loads (see README.md).
Anything else is an AttributeError, and constructing a model raises."""


class _ExactGP:
    """The base class of crmonitor's ExactGPModel."""

    def __init__(self, *_args, **_kwargs):
        raise RuntimeError("gpytorch stand-in: crmonitor's model-predictive part is not available")


class _Namespace:
    def __init__(self, **names):
        self.__dict__.update(names)


models = _Namespace(ExactGP=_ExactGP)
likelihoods = _Namespace(Likelihood=object)
