"""The paper's disparity metrics, in the standard definition and in the released
evaluator's variant (docs/MODEL.md).

Standard: on pixels valid in ground truth with 0 < gt < 512, EPE = mean |pred - gt| and
bad_N = percent of them with error > N px; TEPE compares frame-to-frame changes
|(pred_t - pred_t+1) - (gt_t - gt_t+1)| at the same pixel on pixels valid in both frames.
Released variant: the same errors, but divided by the number of pixels whose error is not
exactly zero (the released evaluator's denominator); samples are pooled over their frames
and averaged weighted by frame count."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MAX_DISPARITY = 512.0
THRESHOLDS = (0.5, 1.0, 2.0, 3.0)
TEMPORAL_THRESHOLDS = (0.5, 1.0, 2.0, 3.0)


@dataclass
class ErrorSums:
    """Sums that pool exactly: errors, counts of valid and of non-zero-error pixels, and
    counts above each threshold."""

    total: float = 0.0
    valid: int = 0
    nonzero: int = 0
    above: dict = field(default_factory=dict)

    @classmethod
    def of(cls, errors: np.ndarray, thresholds) -> "ErrorSums":
        errors = errors.astype(np.float64)
        return cls(float(errors.sum()), int(errors.size), int(np.count_nonzero(errors)),
                   {t: int((errors > t).sum()) for t in thresholds})

    def __add__(self, other: "ErrorSums") -> "ErrorSums":
        keys = set(self.above) | set(other.above)
        return ErrorSums(self.total + other.total, self.valid + other.valid, self.nonzero + other.nonzero,
                         {k: self.above.get(k, 0) + other.above.get(k, 0) for k in keys})

    def summary(self, prefix: str, released: bool) -> dict[str, float]:
        count = max(self.nonzero if released else self.valid, 1e-5 if released else 1)
        out = {prefix: self.total / count if self.valid else float("nan")}
        for t, n in sorted(self.above.items()):
            out[f"{prefix}_bad_{t:g}px"] = 100.0 * n / count if self.valid else float("nan")
        return out


def valid_pixels(gt: np.ndarray, valid: np.ndarray | None) -> np.ndarray:
    ok = np.isfinite(gt) & (gt > 0) & (gt < MAX_DISPARITY)
    return ok if valid is None else ok & (valid > 0.5)


@dataclass
class SequenceErrors:
    """The pooled error sums of one sequence (or sample)."""

    name: str
    n_frames: int
    spatial: ErrorSums
    temporal: ErrorSums

    def metrics(self, released: bool = False) -> dict[str, float]:
        return {**self.spatial.summary("epe", released), **self.temporal.summary("tepe", released)}


def sequence_errors(name: str, pred: np.ndarray, gt: np.ndarray, valid: np.ndarray | None = None) -> SequenceErrors:
    """pred, gt (T, H, W) positive disparity in pixels; valid (T, H, W) optional mask."""
    if pred.shape != gt.shape or pred.ndim != 3:
        raise ValueError(f"prediction {pred.shape} and ground truth {gt.shape} must both be (T, H, W)")
    ok = valid_pixels(gt, valid)
    pred, gt = pred.astype(np.float64), np.where(ok, gt, 0).astype(np.float64)
    spatial = ErrorSums.of(np.abs(pred - gt)[ok], THRESHOLDS)
    both = ok[:-1] & ok[1:]
    change = np.abs((pred[:-1] - pred[1:]) - (gt[:-1] - gt[1:]))
    temporal = ErrorSums.of(change[both], TEMPORAL_THRESHOLDS)
    return SequenceErrors(name, len(pred), spatial, temporal)


def pooled_metrics(results: list[SequenceErrors], released: bool = False) -> dict[str, float]:
    """Standard: every valid pixel of every sequence counts once. Released: each sample's
    metrics averaged, weighted by its number of frames."""
    if not results:
        raise ValueError("no sequences to pool")
    if not released:
        spatial = sum((r.spatial for r in results), ErrorSums())
        temporal = sum((r.temporal for r in results), ErrorSums())
        return {**spatial.summary("epe", False), **temporal.summary("tepe", False)}
    per = [r.metrics(released=True) for r in results]
    weights = np.array([r.n_frames for r in results], float)
    return {k: float(np.average([p[k] for p in per], weights=weights)) for k in per[0]}


def report(results: list[SequenceErrors]) -> dict:
    """The JSON written by dr-eval: per sequence and pooled, both definitions."""
    return {
        "sequences": {r.name: {"frames": r.n_frames, "standard": r.metrics(False), "released": r.metrics(True)}
                      for r in results},
        "pooled": {"standard": pooled_metrics(results, False), "released": pooled_metrics(results, True)},
    }


def format_table(report_: dict, definition: str = "standard") -> str:
    """A plain-text table of the chosen definition: one row per sequence, then the pool."""
    columns = ["epe", "epe_bad_0.5px", "epe_bad_1px", "epe_bad_2px", "epe_bad_3px", "tepe", "tepe_bad_1px", "tepe_bad_3px"]
    rows = [(name, r[definition]) for name, r in report_["sequences"].items()] + [("pooled", report_["pooled"][definition])]
    width = max(len(n) for n, _ in rows)
    lines = [f"{'sequence':<{width}}  " + "  ".join(f"{c:>13}" for c in columns)]
    lines += [f"{n:<{width}}  " + "  ".join(f"{m.get(c, float('nan')):>13.4f}" for c in columns) for n, m in rows]
    return "\n".join(lines)
