"""The residual plot of an identification (:func:`plot_residuals`): it draws the result, it
recomputes nothing."""

from __future__ import annotations

import numpy as np


def plot_residuals(result, path: str, title: str | None = None) -> None:
    """PNG at ``path``: the residuals (simulated minus measured, um) against time (s) of an
    :class:`rotorjax.identification.IdentificationResult`, one panel per displacement signal, one
    line per record, with the residual rms (um) in each panel's legend."""
    from ..plotting import _pyplot, signal_name

    plt = _pyplot()
    k = len(result.labels)
    fig, axes = plt.subplots(k, 1, figsize=(7, 2.2 + 1.8 * k), sharex=True, squeeze=False)
    for j, (ax, label) in enumerate(zip(axes[:, 0], result.labels)):
        for rid, t, r in zip(result.record_ids, result.t, result.residuals):
            e = np.asarray(r)[:, j] * 1e6
            ax.plot(t, e, ".-", ms=2, lw=0.6, label=f"record {rid} (rms {np.sqrt(np.mean(e**2)):.3g} um)")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel(f"{signal_name(label)} residual [um]")
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("t [s]")
    est = ", ".join(f"{n} = {v:.5g}" + ("" if result.std_errors[n] is None else f" +- {result.std_errors[n]:.2g}")
                    for n, v in result.estimates.items())
    fig.suptitle(title or f"residuals, simulated - measured (rms {result.residual_rms * 1e6:.3g} um); {est}",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
