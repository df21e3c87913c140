"""PNG figures: study errors against order (thesis Fig. 4.28 style), criterion map, trajectories."""
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (backend must be chosen first)
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402


def _series(summary, clusters, key):
    rows = sorted((e for e in summary if e["clusters"] == clusters and key + "_mean" in e),
                  key=lambda e: e["order"])
    return (np.array([e["order"] for e in rows]), np.array([e[key + "_mean"] for e in rows]),
            np.array([e[key + "_std"] for e in rows]))


def plot_error_vs_order(result, path, clusters_to_show=None, input_unit="input units"):
    """Forward (mm) and inverse errors against order, training and validation, per cluster count."""
    if clusters_to_show is None:
        clusters_to_show = sorted({1, result.pick["clusters"]} if result.pick
                                  else {result.summary[0]["clusters"]})
    inv_key, inv_unit = ("inv_{}_pa", "Pa") if result.input_unit_to_pa else ("inv_{}", input_unit)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, title, fmt, unit in ((axes[0], "forward kinematics", "fwd_{}_mm", "mm"),
                                 (axes[1], "inverse kinematics", inv_key, inv_unit)):
        for clusters in clusters_to_show:
            for phase, style in (("train", "--"), ("val", "-")):
                order, mean, std = _series(result.summary, clusters, fmt.format(phase))
                if order.size:
                    ax.errorbar(order, mean, yerr=std, fmt="o" + style, capsize=3,
                                label=f"{clusters} cluster(s), {'training' if phase == 'train' else 'validation'}")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("polynomial order")
        ax.set_ylabel(f"mean error [{unit}]")
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_criterion(result, path):
    """Normalised combined criterion over the clusters x orders grid; the pick is circled."""
    clusters = sorted({e["clusters"] for e in result.summary})
    orders = sorted({e["order"] for e in result.summary})
    grid = np.full((len(clusters), len(orders)), np.nan)
    for e in result.summary:
        if "criterion" in e:
            grid[clusters.index(e["clusters"]), orders.index(e["order"])] = e["criterion"]
    fig, ax = plt.subplots(figsize=(max(5.0, 1.5 + 0.7 * len(orders)), max(3.5, 1.2 + 0.35 * len(clusters))))
    # log colours: order 1 dwarfs every other combination on a linear scale
    finite = grid[np.isfinite(grid) & (grid > 0)]
    norm = LogNorm(vmin=finite.min(), vmax=finite.max()) if finite.size and finite.min() < finite.max() else None
    image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", norm=norm)
    ax.set_xticks(range(len(orders)), orders)
    ax.set_yticks(range(len(clusters)), clusters)
    ax.set_xlabel("polynomial order")
    ax.set_ylabel("clusters")
    ax.set_title("normalised combined criterion (log colours)\n(grey: clusters could not be formed)", fontsize=10)
    ax.set_facecolor("0.8")
    if result.pick:
        ax.plot(orders.index(result.pick["order"]), clusters.index(result.pick["clusters"]), "o",
                mfc="none", mec="red", ms=14, mew=2)
    fig.colorbar(image, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_trajectory(targets, reached, path, title):
    """Targets against reached tip positions in 3-D, mm."""
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*targets.T, "k.-", label="targets", ms=3, lw=0.8)
    ax.plot(*reached.T, "r.", label="reached", ms=3)
    ax.plot(*targets[0], "ko", ms=7)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
