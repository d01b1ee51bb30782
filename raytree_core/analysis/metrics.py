"""Error measures between two images (a test image and a reference), on linear values.

* mean absolute, RMSE, max and 99th percentile of |test - ref| over every channel of every pixel;
* relative MSE as pbrt defines it: mean of (test - ref)^2 / (ref + 0.01)^2;
* the share of pixels whose sRGB-encoded 8-bit-scale value differs by more than 4/255 in any
  channel (what a viewer would call a visible difference);
* PSNR in dB on values clipped to [0, 1], with a peak of 1 (inf for identical images).

Means hide a thin object that vanished, hence the max, the percentile and the share.
"""

from __future__ import annotations

import numpy as np

from ..io.imageio import srgb_encode

VISIBLE = 4 / 255


def silhouette_band(polygon_ids: np.ndarray, width: int = 1) -> np.ndarray:
    """Mask of the pixels within ``width`` pixels of a place where the visible polygon changes
    (a silhouette or a polygon's edge), for measures that leave edge aliasing out."""
    ids = np.asarray(polygon_ids)
    edge = np.zeros(ids.shape, dtype=bool)
    dy = ids[1:, :] != ids[:-1, :]
    dx = ids[:, 1:] != ids[:, :-1]
    edge[1:, :] |= dy
    edge[:-1, :] |= dy
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    band = edge.copy()
    for _ in range(width - 1):
        grown = band.copy()
        grown[1:, :] |= band[:-1, :]
        grown[:-1, :] |= band[1:, :]
        grown[:, 1:] |= band[:, :-1]
        grown[:, :-1] |= band[:, 1:]
        band = grown
    return band


def image_errors(test: np.ndarray, ref: np.ndarray, mask: np.ndarray | None = None) -> dict:
    """All the measures above, over the pixels where ``mask`` is True (all when None)."""
    test = np.asarray(test, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    if test.shape != ref.shape:
        raise ValueError(f"image shapes differ: {test.shape} and {ref.shape}")
    if mask is not None:
        test, ref = test[mask], ref[mask]
    test = test.reshape(-1, test.shape[-1])
    ref = ref.reshape(-1, ref.shape[-1])
    if test.size == 0:
        nan = float("nan")
        keys = ("mean_abs", "rmse", "rel_mse", "max", "p99", "share_visible", "psnr_db")
        return {k: nan for k in keys} | {"pixels": 0}
    diff = test - ref
    absd = np.abs(diff)
    mse = float(np.mean(diff * diff))
    clipped = np.clip(test, 0, 1) - np.clip(ref, 0, 1)
    mse_clipped = float(np.mean(clipped * clipped))
    visible = np.abs(srgb_encode(test) - srgb_encode(ref)) > VISIBLE
    return {
        "pixels": int(len(test)),
        "mean_abs": float(absd.mean()),
        "rmse": float(np.sqrt(mse)),
        "rel_mse": float(np.mean(diff * diff / (ref + 0.01) ** 2)),
        "max": float(absd.max()),
        "p99": float(np.percentile(absd.max(axis=1), 99)),
        "share_visible": float(np.mean(visible.any(axis=1))),
        "psnr_db": float("inf") if mse_clipped == 0 else float(-10 * np.log10(mse_clipped)),
    }
