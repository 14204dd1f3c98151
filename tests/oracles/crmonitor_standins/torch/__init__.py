"""Stand-in for torch: only what crmonitor.mpr.learning touches while it loads (see README.md).
Anything else is an AttributeError, and constructing a Tensor raises."""


class Tensor:
    """Used in annotations only."""

    def __init__(self, *_args, **_kwargs):
        raise RuntimeError("torch stand-in: crmonitor's model-predictive part is not available")


class _Cuda:
    @staticmethod
    def is_available():
        return False


cuda = _Cuda()


def device(name):
    """`torch.device("cpu")` at load time: the name, nothing else."""
    return name
