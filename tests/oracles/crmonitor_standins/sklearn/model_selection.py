"""Stand-in for sklearn.model_selection (see ../README.md)."""


def train_test_split(*_args, **_kwargs):
    raise RuntimeError("sklearn stand-in: train_test_split is not available")
