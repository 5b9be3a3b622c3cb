"""The one entry point callers run a kernel through: :func:`run`.

It decides how a kernel runs (:mod:`wfc3gwcs.fast.warmup`): interpreted for the first
small calls of a process (:mod:`wfc3gwcs.fast.interpreted`), else compiled -- loaded from
numba's on-disk cache or compiled -- then over the thread pool of
:mod:`wfc3gwcs.fast.threads`.
"""

from __future__ import annotations

from typing import Any

from . import kernels, warmup
from .threads import execute

__all__ = ["run"]


def run(kernel: Any, head: tuple, inputs: tuple, outputs: tuple, tail: tuple) -> int:
    """Run ``kernel(*head, *inputs, *outputs, *tail)`` over contiguous chunks.

    Parameters
    ----------
    kernel
        A kernel of :mod:`wfc3gwcs.fast.kernels` (``kernels.forward``, ...).
    head, tail : tuple
        Its arguments before the inputs and after the outputs.
    inputs, outputs : tuple of numpy.ndarray
        1-D arrays of one length. Small inputs run in the calling thread; larger ones in
        chunks on a thread pool (the kernels release the GIL). Each point is computed by
        the same compiled code either way, so results are bit-identical.

    Returns
    -------
    int
        The kernel's count of bad points, summed.

    Notes
    -----
    A kernel not yet compiled: the first small calls run it interpreted, then it is
    loaded from numba's on-disk cache or, if it is not there, compiled by a background
    process while small calls stay interpreted; a large call compiles it here
    (:mod:`wfc3gwcs.fast.warmup`).
    """
    if kernel._can_compile:
        interpreted = warmup.first_call(kernel, inputs[0].size)
        if interpreted is not None:
            return interpreted(head, inputs, outputs, tail)
    return execute(kernels.compiled(kernel), head, inputs, outputs, tail, family=kernels,
                   ready=warmup.ensure)
