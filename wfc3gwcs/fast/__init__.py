"""The fast path: the solution's numerics as compiled kernels, and fused chains using them."""

from .fused import KINDS, FusedChain, fuse, unfuse

__all__ = ["KINDS", "FusedChain", "fuse", "unfuse"]
