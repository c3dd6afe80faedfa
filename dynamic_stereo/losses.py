"""The paper's training loss: L1 over every estimate of the cascade, later ones weighted more."""

from __future__ import annotations

import torch


def sequence_weights(n_predictions: int, gamma: float = 0.9) -> list[float]:
    """g^(N-i-1) with g = gamma^(15 / (N-1)): the same decay for any number of iterations."""
    if n_predictions == 1:
        return [1.0]
    g = gamma ** (15 / (n_predictions - 1))
    return [g ** (n_predictions - i - 1) for i in range(n_predictions)]


def sequence_loss(predictions: torch.Tensor, disparity: torch.Tensor, valid: torch.Tensor, gamma: float = 0.9,
                  max_disparity: float = 700.0) -> tuple[torch.Tensor, dict[str, float]]:
    """predictions (N, T, B, 1, H, W): the model's negative disparity; disparity and valid
    (B, T, 1, H, W): positive ground truth and its mask. Pixels count where valid >= 0.5 and
    disparity < ``max_disparity``; the loss is averaged over the T frames. Also returns the
    last estimate's EPE and the fractions of pixels within 1 and 3 px."""
    target = -disparity.transpose(0, 1)  # (T, B, 1, H, W), the model's sign
    mask = (valid.transpose(0, 1) >= 0.5) & (disparity.transpose(0, 1).abs() < max_disparity)
    weights = sequence_weights(len(predictions), gamma)
    loss = predictions.sum() * 0.0  # keeps the graph when no pixel is valid
    n_frames = predictions.shape[1]
    for t in range(n_frames):
        if mask[t].any():
            loss = loss + sum(w * (p[t] - target[t]).abs()[mask[t]].mean() for w, p in zip(weights, predictions)) / n_frames
    err = (predictions[-1] - target).abs()[mask].detach()
    metrics = {"epe": float(err.mean()) if err.numel() else float("nan"),
               "within_1px": float((err < 1).float().mean()) if err.numel() else float("nan"),
               "within_3px": float((err < 3).float().mean()) if err.numel() else float("nan")}
    return loss, metrics
