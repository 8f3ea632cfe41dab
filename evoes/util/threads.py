"""How many torch intra-op threads the driver's own work gets: one.

The driver's work is small tensors: the draws, the update (log-density, loss, backward, Adam) and,
on the serial backend, batched policy forwards. Measured with ``python -m benchmarks run threads``
on a 2-core machine beside other jobs, the update ran 3-7x slower at 2 threads than at 1 at every
size tried (population 500 x 1 parameter to 1,000 x 75,000), and ``make demo``'s MaxEnt 5x slower;
the results are the same bits at either count. Worker processes and Ray actors run at one thread
already (``evoes.backends``). The user's own setting is restored after each piece of work."""

import contextlib
import functools

DRIVER_THREADS = 1


@contextlib.contextmanager
def driver_threads(threads: int | None = None):
    """Run the block with ``threads`` (default ``DRIVER_THREADS``) torch intra-op threads, then
    restore the caller's count."""
    import torch

    threads = DRIVER_THREADS if threads is None else threads
    previous = torch.get_num_threads()
    if previous == threads:
        yield
        return
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


def on_driver_threads(function):
    """``function`` run under ``driver_threads()``."""

    @functools.wraps(function)
    def wrapped(*args, **kwargs):
        with driver_threads():
            return function(*args, **kwargs)

    return wrapped
