"""The linear stage: chip[2]-to-chip[1] terms (Sect. 5.1) and the scale (Sect. 5.2).

Starting from the initial solution's terms, each iteration fits one conformal
transformation per exposure to *both* chips (chip[2] through the current terms) into a
common master frame, and solves the 6 affine terms by weighted least squares from the
chip[2] stars. Every exposure overlaps others on both chips, which is what ties chip[2] to
chip[1]. The alternation with the frames is slow, so the 6 terms are Anderson-accelerated.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from ...solution import LinearTerms
from ..correction import affine_from_linear_terms, linear_terms_from_affine
from .accelerate import Anderson
from .chip_stage import grid_points
from .clipping import clip_residuals
from .conformal import robust_fit
from .master import FrameFit, MasterFrame
from .result import IterationDiagnostics

__all__ = ["LinearStage", "reference_scale"]

log = logging.getLogger(__name__)


class LinearStage:
    """The chip[2]-to-chip[1] iteration (both chips present)."""

    def __init__(self, *, clip: float, clip_floor: float, accelerate: bool,
                 accelerate_memory: int):
        self.clip = clip
        self.clip_floor = clip_floor
        self.anderson = Anderson(accelerate_memory if accelerate else 0, rcond=1e-12,
                                 max_gamma=np.inf)

    def run(self, data, frame: MasterFrame, solutions, edges, *, iterations: int,
            tolerance: float, refused, filt: str, progress=None
            ) -> tuple[np.ndarray, list[IterationDiagnostics]]:
        """Return the fitted 2x3 chip[2]-to-chip[1] affine map and the diagnostics."""
        joint = affine_from_linear_terms(solutions[2].linear)
        diagnostics = []
        gx, gy = grid_points(256)
        grid = np.stack([gx, gy, np.ones_like(gx)])
        for it in range(1, iterations + 1):
            t0 = time.perf_counter()
            fitted = frame.fit(solutions, joint)
            rx, ry = fitted.residuals
            clipped = clip_residuals(rx, ry, data.mag, np.ones(rx.size, dtype=bool), edges,
                                     self.clip, self.clip_floor)
            s2 = clipped.good & (data.chip == 2)
            w = 1.0 / clipped.sigma[s2]
            design = np.stack([fitted.xc[s2], fitted.yc[s2], np.ones(int(s2.sum()))], axis=1)
            target = np.stack([fitted.px[s2], fitted.py[s2]], axis=1)
            new, *_ = np.linalg.lstsq(design * w[:, None], target * w[:, None], rcond=None)
            new = new.T
            change = float(np.abs((new - joint) @ grid).max())
            joint = self.anderson.step(joint.ravel(), new.ravel()).reshape(2, 3)
            frame.threshold = clipped.threshold
            diag = IterationDiagnostics(
                it, "linear", *clipped.rms(rx, ry), int(clipped.good.sum()),
                int((clipped.finite & ~clipped.good).sum()), change,
                {c: int(r.sum()) for c, r in refused.items()}, time.perf_counter() - t0,
                change)
            diagnostics.append(diag)
            log.info("self-calibration %s chip[2]->chip[1] iteration %d: rms %.4f/%.4f px, "
                     "change %.2e px", filt, it, diag.rms_x, diag.rms_y, change)
            if progress is not None:
                progress(diag)
            if change < tolerance:
                break
        return joint, diagnostics

    @staticmethod
    def terms(joint: np.ndarray, lin: LinearTerms) -> LinearTerms:
        """``lin`` with the chip[2]-to-chip[1] terms of ``joint``."""
        return linear_terms_from_affine(joint, lin.scale, lin.DX, lin.DY)


def reference_scale(data, fitted: FrameFit, reference, min_stars: int) -> float:
    """Mean scale of the exposures relative to a reference master frame (Sect. 5.2), each
    divided by its ``vafactor``."""
    ref_ids = np.asarray(reference["star"])
    order = np.argsort(ref_ids)
    ids = data.star_ids[data.star]
    pos = np.clip(np.searchsorted(ref_ids[order], ids), 0, ref_ids.size - 1)
    match = ref_ids[order][pos] == ids
    RX = np.where(match, np.asarray(reference["X"], dtype=float)[order][pos], np.nan)
    RY = np.where(match, np.asarray(reference["Y"], dtype=float)[order][pos], np.nan)
    scales = []
    for e, s in enumerate(data.slices):
        x, y = fitted.fx[s], fitted.fy[s]
        ok = np.isfinite(RX[s]) & np.isfinite(x)
        p = robust_fit(x, y, RX[s], RY[s], ok, min_stars)
        if p is None:
            continue
        va = float(data.metas[e].get("vafactor", 1.0))
        scales.append(np.hypot(p[2], p[3]) / va)
    if not scales:
        raise ValueError("no exposure shares enough stars with the reference master frame")
    return float(np.mean(scales))
