"""Figures in the style of the paper: Fig. 8 (stability grid), Fig. 9 (borderline
responses) and Fig. 12/13 (main scenario).  Uses the non-interactive Agg backend."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.colors  # noqa: E402
import matplotlib.lines  # noqa: E402
import matplotlib.patches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .simulator import SimResult  # noqa: E402


def _save(fig: "plt.Figure", path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return p


def plot_sweep(rows: Sequence[dict], boundary: dict[float, tuple[np.ndarray, np.ndarray]], path: str | Path) -> Path:
    """Fig. 8: 'o' stable, 'x' unstable per (sigma, K_j), one panel per K_e; the
    curve is the boundary of the sufficient condition (48)."""
    kes = sorted({r["K_e"] for r in rows})
    fig, axes = plt.subplots(1, len(kes), figsize=(5.2 * len(kes), 4.2), squeeze=False)
    for ax, ke in zip(axes[0], kes):
        sel = [r for r in rows if r["K_e"] == ke]
        st = [r for r in sel if r["stable"]]
        un = [r for r in sel if not r["stable"]]
        ax.plot([r["sigma"] for r in st], [r["K_j"] for r in st], "o", mfc="none", color="tab:blue",
                ms=9, label="stable (simulated)")
        ax.plot([r["sigma"] for r in un], [r["K_j"] for r in un], "x", color="tab:red", ms=9,
                label="unstable (simulated)")
        if ke in boundary:
            s_b, kj_b = boundary[ke]
            ax.plot(s_b, kj_b, color="tab:orange", lw=2, label="condition boundary (48)")
        ax.set_xlabel(r"$\sigma$")
        ax.set_ylabel(r"$K_j$ [Nm/rad]")
        ax.set_title(f"$K_e$ = {ke:g}")
        ax.grid(alpha=0.3)
    axes[0][0].legend(loc="lower right", fontsize=8)
    fig.suptitle("Stability of the SvEA TC-DF interaction (ideal simulation, Fig. 8)")
    return _save(fig, path)


def plot_responses(results: Sequence[tuple[str, np.ndarray, np.ndarray]], path: str | Path,
                   title: str, ylabel: str = "q [rad]") -> Path:
    """Fig. 9: one trace per (label, t, y)."""
    fig, axes = plt.subplots(len(results), 1, figsize=(8, 2.2 * len(results)), sharex=True, squeeze=False)
    for ax, (label, t, y) in zip(axes[:, 0], results):
        ax.plot(t, y, lw=0.8)
        ax.set_ylabel(ylabel)
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title)
    return _save(fig, path)


def _motor_limit(ax: "plt.Axes", r: SimResult, joint: int) -> None:
    """The motor's torque limit +-tau_m_max, dotted (none drawn for an unlimited motor)."""
    lims = r.meta.get("tau_m_max")
    lim = lims[joint] if lims is not None and joint < len(lims) else np.inf
    if np.isfinite(lim):
        ax.axhline(lim, color="k", lw=0.5, ls=":")
        ax.axhline(-lim, color="k", lw=0.5, ls=":")


def plot_scenario(r: SimResult, path: str | Path, title: str, joint: int = 0) -> Path:
    """Fig. 12/13: q and q_d; tau_j and tau_d; tau_m with its limit; qddot and qddot_c."""
    t = r.t
    fig, ax = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    ax[0].plot(t, r.q[:, joint], label="q")
    ax[0].plot(t, r.q_d[:, joint], "--", label="q_d")
    ax[0].set_ylabel("[rad]")
    ax[1].plot(t, r.tau_d[:, joint], lw=0.7, label=r"$\tau_d$")
    ax[1].plot(t, r.tau_j[:, joint], lw=0.7, label=r"$\tau_j$")
    ax[1].plot(t, r.tau_ext[:, joint], lw=0.7, label=r"$\tau_{ext}$")
    ax[1].set_ylabel("[Nm]")
    ax[2].plot(t, r.tau_m[:, joint], lw=0.5, label=r"$\tau_m$")
    _motor_limit(ax[2], r, joint)
    ax[2].set_ylabel("[Nm]")
    ax[3].plot(t, r.qddot_c[:, joint], lw=0.5, label=r"$\ddot q_c$ (controller)")
    ax[3].plot(t, r.qddot[:, joint], lw=0.5, label=r"$\ddot q$ (true)")
    ax[3].set_ylabel(r"[rad/s$^2$]")
    ax[3].set_xlabel("t [s]")
    for a in ax:
        a.legend(loc="upper right", fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle(title)
    return _save(fig, path)


def plot_joints(r: SimResult, path: str | Path, title: str, joint_names: Sequence[str]) -> list[Path]:
    """:func:`plot_scenario` for each joint: ``path`` itself for one joint, else
    ``<stem>_<joint name><suffix>`` beside it, one per joint."""
    p = Path(path)
    if len(joint_names) == 1:
        return [plot_scenario(r, p, title)]
    return [plot_scenario(r, p.with_name(f"{p.stem}_{nm}{p.suffix}"), f"{nm}: {title}", j)
            for j, nm in enumerate(joint_names)]


def plot_map(rows: Sequence[dict], sigma_48, rate_hz: float, delay: int, path: str | Path) -> Path:
    """The dense Fig. 8 map: per K_e panel, the cells stable in the ideal continuous loop
    (light) and in the sampled loop (dark), and the curve of (48)."""
    kes = sorted({r["K_e"] for r in rows})
    fig, axes = plt.subplots(1, len(kes), figsize=(5.6 * len(kes), 4.6), squeeze=False)
    for ax, ke in zip(axes[0], kes):
        sel = [r for r in rows if r["K_e"] == ke]
        sig = np.array(sorted({r["sigma"] for r in sel}))
        kj = np.array(sorted({r["K_j"] for r in sel}))
        code = np.zeros((kj.size, sig.size))
        for r in sel:
            i, j = int(np.searchsorted(kj, r["K_j"])), int(np.searchsorted(sig, r["sigma"]))
            code[i, j] = {(False, False): 0, (True, False): 1, (True, True): 2, (False, True): 3}[
                (r["stable_continuous"], r["stable_sampled"])]
        cmap = matplotlib.colors.ListedColormap(["#f4c7c3", "#b7d7f0", "#4a90c8", "#9bd39b"])
        ds, dk = (sig[1] - sig[0]) / 2 if sig.size > 1 else 0.5, (kj[1] - kj[0]) / 2 if kj.size > 1 else 5.0
        ax.imshow(code, origin="lower", aspect="auto", cmap=cmap, vmin=-0.5, vmax=3.5,
                  extent=(sig[0] - ds, sig[-1] + ds, kj[0] - dk, kj[-1] + dk), interpolation="nearest")
        kk = np.linspace(kj[0], kj[-1], 200)
        ax.plot(sigma_48(kk), kk, color="tab:orange", lw=2, label="(48) boundary")
        ax.set_xlim(sig[0] - ds, sig[-1] + ds)
        ax.set_xlabel(r"$\sigma$")
        ax.set_ylabel(r"$K_j$ [Nm/rad]")
        ax.set_title(f"$K_e$ = {ke:g} Nm/rad")
    handles = [matplotlib.patches.Patch(color="#f4c7c3", label="unstable"),
               matplotlib.patches.Patch(color="#b7d7f0", label="stable: continuous only"),
               matplotlib.patches.Patch(color="#4a90c8", label=f"stable: continuous and {rate_hz:g} Hz, "
                                                               f"{delay} cycle(s) late"),
               matplotlib.patches.Patch(color="#9bd39b", label="stable: sampled only"),
               matplotlib.lines.Line2D([], [], color="tab:orange", lw=2, label="(48) boundary")]
    axes[0][-1].legend(handles=handles, loc="lower right", fontsize=8)
    fig.suptitle("SvEA TC-DF stability map (Fig. 8 setup): ideal continuous loop (time domain) "
                 "and the sampled loop")
    return _save(fig, path)


def plot_bench_cases(runs: Sequence[tuple[str, SimResult]], path: str | Path, title: str, joint: int = 0) -> Path:
    """Fig. 14/15 style, one row per case: q and q_d; tau_d, tau_j and tau_m (its limit dotted)."""
    fig, ax = plt.subplots(len(runs), 2, figsize=(12, 2.4 * len(runs)), sharex=True, squeeze=False)
    for row, (caption, r) in zip(ax, runs):
        t = r.t
        row[0].plot(t, r.q[:, joint], lw=0.8, label="q")
        row[0].plot(t, r.q_d[:, joint], "--", lw=0.8, label="q_d")
        row[0].set_ylabel("[rad]")
        row[0].set_title(caption, fontsize=8, loc="left")
        row[1].plot(t, r.tau_m[:, joint], lw=0.4, color="0.6", label=r"$\tau_m$")
        row[1].plot(t, r.tau_d[:, joint], lw=0.7, label=r"$\tau_d$")
        row[1].plot(t, r.tau_j[:, joint], lw=0.7, label=r"$\tau_j$")
        _motor_limit(row[1], r, joint)
        row[1].set_ylabel("[Nm]")
        for a in row:
            a.grid(alpha=0.3)
            a.legend(loc="upper right", fontsize=7)
    for a in ax[-1]:
        a.set_xlabel("t [s]")
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)
