"""The fast path: fused compiled kernels behind the composable chains."""

from .fused import KINDS, FusedChain, fuse, unfuse

__all__ = ["KINDS", "FusedChain", "fuse", "unfuse"]
