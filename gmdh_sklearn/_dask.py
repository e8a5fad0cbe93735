"""joblib on a dask scheduler for a command's ``--dask ADDRESS`` option."""


def use_dask(stack, address):
    """Route joblib to the dask scheduler at ``address`` for ``stack``'s life.

    Returns the ``distributed.Client``; raises ``ValueError`` with the fix
    when dask.distributed is missing or the scheduler cannot be reached, so
    each command can print it as its own one-line error.
    """
    try:
        from distributed import Client
    except ImportError:
        raise ValueError(
            "--dask needs dask.distributed: pip install 'dask[distributed]'."
        ) from None
    from joblib import parallel_config

    try:
        client = stack.enter_context(Client(address, timeout="30s"))
    except (OSError, TimeoutError, ValueError) as exc:
        raise ValueError(
            f"--dask: cannot connect to {address!r} ({exc}); pass the address of "
            "a running dask scheduler."
        ) from None
    stack.enter_context(parallel_config(backend="dask"))
    return client
