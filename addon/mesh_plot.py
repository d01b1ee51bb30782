"""The mesh-size comparison's plot of error against time, free of bpy: it is drawn where the
comparison runs, a plain Python process (addon/jobs.py) as well as Blender."""

from __future__ import annotations

from .core import table


def needs_mesh(name):
    return table.algorithm(name).needs_mesh


STYLES = ("o-", "s--", "^-.", "d:")  # the plot's curves, one per algorithm with a mesh size


def plot_function():
    """A matplotlib plot of error against time, or None when Blender's Python has no
    matplotlib (Debian's Blender usually has not): the report then has no plot."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except Exception:
        return None

    def plot(results, path):
        fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
        # One curve per algorithm with a mesh size, in the order the comparison ran them; the
        # reference (the first record, A's ray per pixel) is the vertical line.
        meshed = [r for r in results["records"] if needs_mesh(r["algorithm"])]
        for alg, style in zip(dict.fromkeys(r["algorithm"] for r in meshed), STYLES, strict=False):
            recs = [r for r in meshed if r["algorithm"] == alg]
            if recs:
                xs = [r["seconds"] for r in recs]
                ys = [max(r["errors"]["rmse"], 1e-12) for r in recs]
                ax.plot(xs, ys, style, label=alg)
                for r, x, y in zip(recs, xs, ys, strict=True):
                    ax.annotate(f"n={r['mesh']}", (x, y), fontsize=8)
        ref = results["records"][0]
        ax.axvline(ref["seconds"], color="grey", ls="--", label=ref["algorithm"])
        ax.set_yscale("log")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("RMSE against A (linear)")
        ax.legend()
        fig.tight_layout()
        fig.savefig(path)
        plt.close(fig)

    return plot
