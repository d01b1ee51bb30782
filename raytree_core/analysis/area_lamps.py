"""Calibrated A against a converged reference as the area lamps' k x k shadow rays grow
(docs/cycles.md, "Area lamps"): the error and the render time at each k, and their plot.
scripts/area_lamp_sweep.py renders the Cycles reference and calls these."""

from __future__ import annotations

import dataclasses
import time

from ..algorithms.render import render
from . import metrics


def with_area_samples(scene, k):
    """A copy of ``scene`` whose area lamps (flaps) are traced with k x k cells."""
    lights = [
        dataclasses.replace(lt, samples=int(k)) if lt.kind == "flap" else lt for lt in scene.lights
    ]
    return dataclasses.replace(scene, lights=lights)


def sweep(scene, reference, ks, repeats=3, regions=None):
    """[{k, rel_mse, rel_mse_all, seconds, regions}] of calibrated A at each k against
    ``reference`` ((H, W, 3) linear), silhouettes masked as the comparison's report masks them,
    and over each of ``regions`` ({name: (H, W) bool}) too; seconds is the best CPU time of
    ``repeats`` single-process renders."""
    rows, mask = [], None
    for k in ks:
        variant = with_area_samples(scene, k)
        best, result = float("inf"), None
        for _ in range(max(1, repeats)):
            t0 = time.process_time()
            result = render(variant, "A")
            best = min(best, time.process_time() - t0)
        if mask is None:
            mask = ~metrics.silhouette_band(result.polygon_ids)
        rows.append(
            {
                "k": int(k),
                "rel_mse": metrics.image_errors(result.image, reference, mask)["rel_mse"],
                "rel_mse_all": metrics.image_errors(result.image, reference)["rel_mse"],
                "seconds": best,
                "regions": {
                    name: metrics.image_errors(result.image, reference, mask & region)["rel_mse"]
                    for name, region in (regions or {}).items()
                },
            }
        )
    return rows


def plot(rows, path, title, noise_floor=None):
    """Error against k and time against k, side by side, as a PNG (needs matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ks = [r["k"] for r in rows]
    fig, (ax_e, ax_t) = plt.subplots(1, 2, figsize=(9, 3.4))
    ax_e.loglog(ks, [r["rel_mse"] for r in rows], "o-", label="calibrated A vs Cycles")
    for name in rows[0].get("regions", {}):
        ax_e.loglog(ks, [r["regions"][name] for r in rows], "s--", label=name)
    if noise_floor is not None:
        ax_e.axhline(noise_floor, color="grey", ls="--", label="Cycles noise floor")
    ax_e.set_xlabel("k (k x k shadow rays per area lamp)")
    ax_e.set_ylabel("relative MSE (silhouettes masked)")
    ax_e.legend(fontsize=8)
    ax_t.plot(ks, [r["seconds"] for r in rows], "o-")
    ax_t.set_xlabel("k")
    ax_t.set_ylabel("calibrated A, CPU seconds")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
