"""Outlier clipping of the master-frame residuals, written once for both stages."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Clipped", "clip_residuals", "magnitude_bins", "sigma_by_bin"]


def magnitude_bins(mag: np.ndarray, n_bins: int = 8) -> np.ndarray:
    """Edges of ``n_bins`` magnitude bins of equal counts (outer edges infinite)."""
    edges = np.unique(np.quantile(mag, np.linspace(0, 1, n_bins + 1)))
    if edges.size < 2:
        edges = np.array([mag.min() - 1, mag.max() + 1])
    edges[0], edges[-1] = -np.inf, np.inf
    return edges


def sigma_by_bin(rx, ry, mag, mask, edges, floor: float = 1e-4):
    """Robust 1-D sigma of ``(rx, ry)`` in each magnitude bin (1.4826 MAD about 0).

    Returns ``(sigma per bin, bin of each measurement, measurements per bin)``; bins with
    fewer than 5 measurements are interpolated from their neighbours.
    """
    b = np.clip(np.searchsorted(edges, mag, side="right") - 1, 0, edges.size - 2)
    sig = np.zeros(edges.size - 1)
    n = np.zeros(edges.size - 1, dtype=int)
    for k in range(edges.size - 1):
        sel = mask & (b == k)
        n[k] = int(sel.sum())
        if n[k] >= 5:
            sig[k] = 1.4826 * np.median(np.abs(np.concatenate([rx[sel], ry[sel]])))
    good = n >= 5
    if not good.any():
        sig[:] = 0.01
    else:
        sig[~good] = np.interp(np.nonzero(~good)[0], np.nonzero(good)[0], sig[good])
    return np.maximum(sig, floor), b, n


@dataclass(frozen=True)
class Clipped:
    """Result of :func:`clip_residuals`.

    Attributes
    ----------
    good : numpy.ndarray
        Finite measurements within the threshold in both coordinates.
    finite : numpy.ndarray
        Measurements with finite residuals.
    sigma : numpy.ndarray
        Robust sigma at each measurement's magnitude, pixels.
    threshold : numpy.ndarray
        ``max(clip * sigma, floor)`` per measurement, pixels.
    sigma_bins, bin_counts : numpy.ndarray
        Sigma and number of measurements per magnitude bin.
    """

    good: np.ndarray
    finite: np.ndarray
    sigma: np.ndarray
    threshold: np.ndarray
    sigma_bins: np.ndarray
    bin_counts: np.ndarray

    def rms(self, rx, ry) -> tuple[float, float]:
        """68.27th percentiles of ``|rx|, |ry|`` over the good measurements."""
        return (float(np.percentile(np.abs(rx[self.good]), 68.27)),
                float(np.percentile(np.abs(ry[self.good]), 68.27)))


def clip_residuals(rx, ry, mag, mask, edges, clip: float, floor: float) -> Clipped:
    """Clip ``(rx, ry)`` at ``max(clip * sigma(mag), floor)``, sigma measured on ``mask``."""
    finite = np.isfinite(rx) & np.isfinite(ry)
    sigma_bins, bin_index, bin_n = sigma_by_bin(rx, ry, mag, finite & mask, edges)
    sig = sigma_bins[bin_index]
    threshold = np.maximum(clip * sig, floor)
    with np.errstate(invalid="ignore"):
        good = finite & (np.abs(rx) < threshold) & (np.abs(ry) < threshold)
    return Clipped(good, finite, sig, threshold, sigma_bins, bin_n)
