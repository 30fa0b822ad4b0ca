"""dexdata: a reproducible data engine for dexterous robot hands."""

__version__ = "0.1.0"


def load_release(path, task=None, hand=None, as_pandas=False, verify=True):
    """A release's demonstrations as a pyarrow dataset or pandas frame (:func:`dexdata.release.load_release`):
    the format version checked, and (``verify``, default) the files it reads checked against the checksums."""
    from dexdata.release.verify import load_release as _load

    return _load(path, task=task, hand=hand, as_pandas=as_pandas, verify=verify)
