"""Figures of the unbalance response and of the ISO 14839-3 sensitivity (matplotlib, Agg backend).
They draw results of :mod:`rotorjax.response` and :mod:`rotorjax.margins`; no physics here."""

from __future__ import annotations

import numpy as np

from .plotting import _pyplot, signal_name


def _shade_unstable(ax, omegas, stable):
    """Grey bands over the speeds where the loop is unstable (no steady state)."""
    w = np.asarray(omegas)
    bad = ~np.asarray(stable)
    i = 0
    first = True
    while i < len(w):
        if bad[i]:
            j = i
            while j + 1 < len(w) and bad[j + 1]:
                j += 1
            lo = w[i - 1] if i > 0 else w[i]
            hi = w[j + 1] if j + 1 < len(w) else w[j]
            lo, hi = 0.5 * (lo + w[i]), 0.5 * (hi + w[j])
            ax.axvspan(lo if i > 0 else w[i], hi if j + 1 < len(w) else w[j], color="0.85", zorder=0,
                       label="unstable (no steady state)" if first else None)
            first = False
            i = j + 1
        else:
            i += 1


def plot_unbalance_response(response, peaks, operating, title: str, path: str) -> None:
    """Bode plot (amplitude in um on a log axis and phase in degrees against speed) and polar plot
    (the phasors' real and imaginary parts, um) of an :class:`rotorjax.response.UnbalanceResponse`;
    unstable speeds shaded and left out, the critical speeds ``peaks``
    (:func:`rotorjax.response.critical_speeds`) marked, the operating range ``(lo, hi)`` rad/s
    hatched."""
    plt = _pyplot()
    w = np.asarray(response.omegas)
    st = np.asarray(response.stable)
    amp = np.where(st[:, None], response.amplitude, np.nan) * 1e6
    ph = np.where(st[:, None], np.degrees(np.unwrap(response.phase, axis=0)), np.nan)
    fig = plt.figure(figsize=(11, 5.5))
    ax_a = fig.add_subplot(2, 2, 1)
    ax_p = fig.add_subplot(2, 2, 3, sharex=ax_a)
    ax_o = fig.add_subplot(1, 2, 2)
    for k, label in enumerate(response.labels):
        ax_a.semilogy(w, amp[:, k], lw=1.2, label=signal_name(label))
        ax_p.plot(w, ph[:, k], lw=1.2)
        z = np.where(st, response.phasors[:, k], np.nan) * 1e6
        ax_o.plot(z.real, z.imag, lw=1.2, label=signal_name(label))
    for ax in (ax_a, ax_p):
        _shade_unstable(ax, w, st)
        if operating is not None:
            ax.axvspan(operating[0], operating[1], facecolor="none", edgecolor="g", hatch="//", lw=0.0,
                       label="operating range" if ax is ax_a else None)
        ax.grid(alpha=0.3)
    for c in peaks:
        ax_a.axvline(c.speed, color="r", ls="--", lw=0.7)
    if peaks:
        ax_a.text(peaks[0].speed, np.nanmax(amp), f" N_c = {peaks[0].speed:.4g} rad/s", color="r", fontsize=8,
                  va="top")
    ax_a.set_ylabel("amplitude [um]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("Rotor speed Omega [rad/s]")
    ax_a.legend(fontsize=7)
    ax_o.axhline(0.0, color="k", lw=0.5)
    ax_o.axvline(0.0, color="k", lw=0.5)
    ax_o.set_aspect("equal", adjustable="datalim")
    ax_o.set_xlabel("Re [um]")
    ax_o.set_ylabel("Im [um]")
    ax_o.set_title("polar (stable speeds)", fontsize=9)
    ax_o.grid(alpha=0.3)
    ax_o.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_sensitivity(margins, title: str, path: str, max_curves: int = 5) -> None:
    """|S_jj| in dB against frequency (log axis) at up to ``max_curves`` stable speeds of a
    :class:`rotorjax.margins.SensitivityMargins`, every bearing axis, with the ISO 14839-3 zone limits
    (9.5, 12, 14 dB); beside it the peak per axis against speed."""
    from .margins import ZONE_LIMITS_DB

    plt = _pyplot()
    fig, (ax_s, ax_p) = plt.subplots(1, 2, figsize=(11, 4.2))
    stable = np.nonzero(margins.stable)[0]
    pick = stable if len(stable) <= max_curves else stable[np.linspace(0, len(stable) - 1, max_curves).round().astype(int)]
    styles = ["-", "--", ":", "-."]
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for n, i in enumerate(pick):
        for k, label in enumerate(margins.labels):
            ax_s.semilogx(margins.frequencies, margins.magnitude_db[i, :, k], color=colors[n % len(colors)],
                          ls=styles[k % len(styles)], lw=1.0,
                          label=f"Omega {margins.omegas[i]:.4g} rad/s, {label}" if (k == 0 or len(pick) == 1) else None)
    for zone, limit in ZONE_LIMITS_DB:
        for ax in (ax_s, ax_p):
            ax.axhline(limit, color="k", lw=0.6, ls="--")
        ax_s.text(margins.frequencies[0], limit, f" {zone}/{chr(ord(zone) + 1)} {limit:g} dB", fontsize=7, va="bottom")
    ax_s.set_xlabel("frequency [rad/s]")
    ax_s.set_ylabel("|S| [dB]")
    ax_s.grid(alpha=0.3, which="both")
    if len(pick):
        ax_s.legend(fontsize=7)
    else:
        ax_s.text(0.5, 0.5, "unstable at every speed", transform=ax_s.transAxes, ha="center")
    for k, label in enumerate(margins.labels):
        ax_p.plot(margins.omegas, margins.peak_db[:, k], marker=".", ls=styles[k % len(styles)], lw=1.0, label=label)
    _shade_unstable(ax_p, margins.omegas, margins.stable)
    ax_p.set_xlabel("Rotor speed Omega [rad/s]")
    ax_p.set_ylabel("peak |S| [dB]")
    ax_p.grid(alpha=0.3)
    ax_p.legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
