"""Figures (matplotlib, Agg backend). Plots never recompute physics: they draw results."""

from __future__ import annotations

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def signal_name(label: str) -> str:
    """A displacement signal's name as a reader says it: ``"x_p1"`` (a plane and a sensor number,
    the flexible shaft's labels) -> ``"x at sensor 1"``; any other label as it is (``"x"``,
    ``"shaft X"``, ``"rim X"``)."""
    axis, sep, where = label.partition("_p")
    if sep and axis and where.isdigit():
        return f"{axis} at sensor {where}"
    return label


def _first_after_stop(valid):
    """Index of the first sample after a stop (it holds the stop state's displacements), or None."""
    after = np.nonzero(~valid)[0]
    return int(after[0]) if after.size else None


def _adaptive_gains(states):
    """The adaptive gains ``(Gp, Hp)`` a controller-state series holds (arrays (N, ...)), found by
    their field names anywhere in the state's pytree (ADR's :class:`rotorjax.controllers.ADRState`,
    also nested, e.g. in an observer's state); ``None`` for either that is not there."""
    found = {}

    def visit(node, depth=0):
        if node is None or depth > 4:
            return
        for name in ("Gp", "Hp"):
            if name not in found and getattr(node, name, None) is not None:
                found[name] = np.asarray(getattr(node, name))
        for name in getattr(type(node), "__dataclass_fields__", {}):
            if name not in ("Gp", "Hp"):
                visit(getattr(node, name, None), depth + 1)

    visit(states)
    return found.get("Gp"), found.get("Hp")


def orbit_pairs(labels) -> list[tuple[int, int]]:
    """Index pairs ``(i, j)`` of the displacement signals that form one station's orbit: a label
    with ``x`` or ``X`` as a word (``"x"``, ``"x_p1"``, ``"shaft X"``) and the same label with
    ``y``/``Y`` in its place."""
    import re

    labels = list(labels)
    pairs = []
    for i, a in enumerate(labels):
        m = re.search(r"(?<![A-Za-z])([xX])(?![A-Za-z])", a)
        if not m:
            continue
        b = a[:m.start()] + ("y" if m.group(1) == "x" else "Y") + a[m.end():]
        if b in labels:
            pairs.append((i, labels.index(b)))
    return pairs


def _station(label: str) -> str:
    """The station an x signal names, for the orbit's legend: ``"x_p1"`` -> ``"sensor 1"``,
    ``"shaft X"`` -> ``"shaft"``, ``"x"`` -> ``"orbit"``."""
    import re

    name = re.sub(r"(?<![A-Za-z])[xX](?![A-Za-z])", "", signal_name(label)).strip(" _")
    name = name[3:] if name.startswith("at ") else name
    return name or "orbit"


def _limit(peak: float) -> float:
    """A symmetric axis limit just above ``peak`` (> 0), within 10 % of it."""
    return 1.08 * peak if peak > 0 else 1.0


def plot_time_series(result, title: str, path: str, clearance: float | None = None, labels=None,
                     currents=None, currents_note: str | None = None) -> None:
    """Displacements over time (auto-scaled, air gap drawn as a line), their magnitude on a log
    scale, the adaptive gains where the run holds them, the control currents where given, and the
    orbits.

    ``result``: a single-run :class:`rotorjax.Solution` with its series; ``clearance`` in m;
    ``labels``: the displacement signals to draw (default all; the plants' ``plot_labels`` give
    the thesis' legends, e.g. shaft X and rim X for the hub), named in the legend by
    :func:`signal_name`.

    Panels: (1) the displacements, mm or um (whichever the largest sample reads in), the
    y-limits just above the largest |displacement| drawn (or the air gap where that is within
    1.5x of it), so micrometre behaviour is visible; the air gap ``+-clearance`` is a dashed
    line (named "off scale" where it lies outside).
    (2) |displacement| per signal on a log scale, where a steady exponential growth or decay is
    a straight line. (3) where ``result.controller_states`` holds ADR's ``Gp``/``Hp``
    (:class:`rotorjax.controllers.ADRState`, Eq. 4.17/4.18), their entries (up to 4 per gain;
    beyond that the Frobenius norm). Right: the orbit (y against x) of each station that
    :func:`orbit_pairs` finds, equal axes, the clearance circle where it is within 3x of the
    orbit; the last fifth of the run is drawn dark (and the axes fit it where the start of the
    run reaches more than 3x further out). With orbits, panel (2) draws each station's radius
    ``sqrt(x^2 + y^2)`` instead of ``|x|``, ``|y|``.
    (4) where ``currents`` (:class:`rotorjax.metrics.ControlCurrents`, the control law evaluated
    on the run's saved states by :func:`rotorjax.metrics.control_currents`) is given: the control
    current of each bearing axis, A, with the bias current ``+-IB`` as a dotted line and, where the
    plant models its coils, the coils' limit on the control current as a dashed line (each named
    "off scale" where it lies outside the axis, which is scaled to the currents and takes in a
    line within 3x of their largest value). ``currents_note``: where there are no currents to draw, the reason,
    written under the figure (no panel, no invented numbers).

    A run stopped at the air gap is drawn up to the stop, the stop state last (the series holds
    it after the stop) and the time marked; when that is within the first half of the horizon
    the time axis ends just after it (in ms below 0.1 s), so an event within milliseconds is not
    lost on an empty horizon. Nothing is recomputed: every line is a sample the result holds.
    """
    import textwrap

    plt = _pyplot()
    pairs = orbit_pairs(result.labels)
    ts = np.asarray(result.ts)
    valid = np.asarray(result.valid)
    disp_m = np.asarray(result.displacements)
    stopped = bool(np.asarray(result.stopped))
    t_stop = float(np.asarray(result.metrics.t_final)) if stopped else None
    after = _first_after_stop(valid) if stopped else None
    horizon = float(ts[-1] - ts[0])
    zoom = stopped and t_stop < ts[0] + 0.5 * horizon
    t_max = ts[0] + 1.15 * (t_stop - ts[0]) if zoom and t_stop > ts[0] else ts[-1]
    tscale, tunit = (1e3, "ms") if t_max - ts[0] < 0.1 else (1.0, "s")

    # which signals are drawn, and their samples (the stop state appended at the stop time)
    series = []
    for i, label in enumerate(result.labels):
        at_gap = (after is not None and clearance is not None
                  and abs(disp_m[after, i]) >= 0.999 * clearance)
        if labels is not None and label not in labels and not at_gap:
            continue
        t, y = ts[valid], disp_m[valid, i]
        if after is not None:
            t, y = np.append(t, t_stop), np.append(y, disp_m[after, i])
        chosen = labels is None or label in labels
        series.append((i, label, t, y, chosen))
    drawn = np.concatenate([s[3] for s in series]) if series else np.zeros(1)
    drawn = drawn[np.isfinite(drawn)]
    peak = float(np.max(np.abs(drawn))) if drawn.size else 0.0
    dscale, dunit = (1e3, "mm") if peak >= 1e-4 or peak == 0 else (1e6, "um")

    Gp, Hp = _adaptive_gains(result.controller_states)
    gains = [(n, g) for n, g in (("Gp", Gp), ("Hp", Hp)) if g is not None and g.shape[:1] == ts.shape]
    rows = 2 + (1 if gains else 0) + (1 if currents is not None else 0)
    fig = plt.figure(figsize=(12.5 if pairs else 8, 2.6 * rows + 0.8))
    grid = fig.add_gridspec(rows, 2 if pairs else 1, width_ratios=[1.75, 1] if pairs else None)
    ax = fig.add_subplot(grid[0, 0])
    axes = [ax] + [fig.add_subplot(grid[r, 0], sharex=ax) for r in range(1, rows)]
    colours = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:cyan", "k", "tab:orange", "tab:brown"]

    for i, label, t, y, chosen in series:
        c = colours[i % len(colours)]
        name = signal_name(label) + ("" if chosen else " (reached the gap)")
        few = t.size < 20
        ax.plot(t * tscale, y * dscale, color=c, ls="-" if chosen else "--", lw=0.9,
                marker="." if few else None, label=name)
        if not pairs:
            mag = np.abs(y)
            axes[1].semilogy(t * tscale, np.where(mag > 0, mag * dscale, np.nan), color=c,
                             ls="-" if chosen else "--", lw=0.8, marker="." if few else None)
    for n, (i, j) in enumerate(pairs):  # a station's radius: smooth where it whirls, unlike |x|
        t = ts[valid]
        r = np.hypot(disp_m[valid, i], disp_m[valid, j])
        if after is not None:
            t, r = np.append(t, t_stop), np.append(r, np.hypot(disp_m[after, i], disp_m[after, j]))
        axes[1].semilogy(t * tscale, np.where(r > 0, r * dscale, np.nan), color=colours[n % len(colours)], lw=0.9,
                         marker="." if t.size < 20 else None, label=_station(result.labels[i]))
    lim = _limit(peak * dscale)
    if clearance is not None and clearance <= 1.5 * peak:  # the gap is near: show it (limits within 2x)
        lim = max(lim, 1.05 * clearance * dscale)
    ax.set_ylim(-lim, lim)
    if clearance is not None:
        gap = clearance * dscale
        inside = gap <= lim
        for sign in (1, -1):
            ax.axhline(sign * gap, color="0.3", ls="--", lw=0.9,
                       label=(f"air gap +-{clearance * 1e3:g} mm" + ("" if inside else " (off scale)"))
                       if sign == 1 else None)
        axes[1].axhline(gap, color="0.3", ls="--", lw=0.9)
    ax.set_ylabel(f"displacement [{dunit}]")
    ax.legend(loc="upper right", fontsize=7, ncol=2)
    axes[1].set_ylabel(f"radius sqrt(x^2 + y^2) [{dunit}]" if pairs else f"|displacement| [{dunit}]")
    if pairs:
        axes[1].legend(loc="lower right", fontsize=7, ncol=2)
    if gains:
        gx = axes[2]
        for k, (n, g) in enumerate(gains):
            shape = g.shape[1:]
            g = g.reshape(g.shape[0], -1)
            ls = "-" if k == 0 else ":"
            if g.shape[1] <= 4:
                for j in range(g.shape[1]):
                    idx = ", ".join(str(int(v)) for v in np.unravel_index(j, shape))
                    gx.plot(ts[valid] * tscale, g[valid, j], ls=ls, lw=0.9, label=f"{n}[{idx}]")
            else:
                gx.plot(ts[valid] * tscale, np.linalg.norm(g[valid], axis=1), ls=ls, lw=1.0, label=f"||{n}||_F")
        gx.set_ylabel("adaptive gains\n[controller units]")
        gx.legend(loc="best", fontsize=7, ncol=2)
    if currents is not None:
        _current_panel(axes[-1], currents, tscale, colours)
    for a in axes:
        a.grid(alpha=0.3)
        if stopped:
            a.axvline(t_stop * tscale, color="k", ls=":", lw=0.8)
    if stopped:
        when = f"{t_stop * 1e3:.3g} ms" if t_stop < 0.1 else f"{t_stop:.3g} s"
        ax.text(0.02, 0.04, f"reached the air gap at {when}" + (f" (of a {horizon:g} s horizon)" if zoom else ""),
                transform=ax.transAxes, fontsize=8, va="bottom", ha="left")
    ax.set_xlim(ts[0] * tscale, t_max * tscale)
    axes[-1].set_xlabel(f"simulation time [{tunit}]")
    for a in axes[:-1]:
        a.tick_params(labelbottom=False)

    if pairs:
        ox = fig.add_subplot(grid[:, 1])
        t_valid = ts[valid]
        t_late = t_valid[0] + 0.8 * (t_valid[-1] - t_valid[0]) if t_valid.size else ts[0]
        r_peak = r_late_peak = 0.0
        for n, (i, j) in enumerate(pairs):
            x, y = disp_m[valid, i], disp_m[valid, j]
            if after is not None:
                x, y = np.append(x, disp_m[after, i]), np.append(y, disp_m[after, j])
            tt = np.append(t_valid, t_stop) if after is not None else t_valid
            c = colours[n % len(colours)]
            ox.plot(x * dscale, y * dscale, color=c, lw=0.5, alpha=0.35)
            late = tt >= t_late
            ox.plot(x[late] * dscale, y[late] * dscale, color=c, lw=1.0, label=_station(result.labels[i]))
            r = np.hypot(x, y)
            fin = np.isfinite(r)
            r_peak = max(r_peak, float(r[fin].max()) if fin.any() else 0.0)
            r_late_peak = max(r_late_peak, float(r[fin & late].max()) if (fin & late).any() else 0.0)
        olim = _limit(r_peak * dscale)
        clipped = r_late_peak > 0 and r_peak > 3 * r_late_peak  # zoom on the late orbit, the transient clipped
        if clipped:
            olim = _limit(r_late_peak * dscale)
        if clearance is not None and clearance * dscale <= 3 * olim:
            phi = np.linspace(0, 2 * np.pi, 361)
            ox.plot(clearance * dscale * np.cos(phi), clearance * dscale * np.sin(phi), color="0.3", ls="--",
                    lw=0.9, label="clearance")
            olim = max(olim, 1.04 * clearance * dscale)
        ox.set_xlim(-olim, olim)
        ox.set_ylim(-olim, olim)
        ox.set_aspect("equal", adjustable="box")
        ox.set_xlabel(f"x [{dunit}]")
        ox.set_ylabel(f"y [{dunit}]")
        ox.set_title("orbits (dark: last fifth of the run" + ("; axes on it, the start clipped)" if clipped else ")"),
                     fontsize=9)
        ox.legend(loc="upper right", fontsize=7)
        ox.grid(alpha=0.3)
    fig.suptitle("\n".join(textwrap.wrap(title, 110)), fontsize=9)
    if currents is None and currents_note:
        fig.text(0.01, 0.005, "\n".join(textwrap.wrap("control current not drawn: " + currents_note, 150)),
                 fontsize=7, va="bottom", ha="left", color="0.25")
        fig.tight_layout(rect=(0, 0.04, 1, 1))
    else:
        fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _current_panel(ax, currents, tscale, colours) -> None:
    """Panel (4) of :func:`plot_time_series`: each axis' control current (A) over its valid
    samples, the bias current and the coils' limit as lines."""
    valid = np.asarray(currents.valid, dtype=bool)
    t = np.asarray(currents.ts)[valid]
    cur = np.asarray(currents.currents).reshape(np.shape(currents.ts)[0], -1)[valid]
    for j in range(cur.shape[1]):
        name = currents.labels[j] if j < len(currents.labels) else str(j)
        ax.plot(t * tscale, cur[:, j], color=colours[(j + 2) % len(colours)], lw=0.9,
                marker="." if t.size < 20 else None, label=f"axis {name}")
    finite = cur[np.isfinite(cur)]
    peak = float(np.max(np.abs(finite))) if finite.size else 0.0
    lim = _limit(peak)
    bias, limit = float(currents.bias), currents.limit
    for level in (bias, limit):
        if level is not None and np.isfinite(level) and level <= 3 * peak:  # near: in range
            lim = max(lim, 1.05 * level)
    ax.set_ylim(-lim, lim)
    lines = [(bias, ":", "0.3", f"bias current +-{bias:g} A")]
    if limit is not None and np.isfinite(limit):
        lines.append((limit, "--", "tab:red", f"coil limit +-{limit:g} A"))
    for level, ls, colour, text in lines:
        off = "" if level <= lim else " (off scale)"
        for sign in (1, -1):
            ax.axhline(sign * level, color=colour, ls=ls, lw=0.9, label=text + off if sign == 1 else None)
    ax.set_ylabel("control current [A]")
    ax.legend(loc="upper right", fontsize=7, ncol=2)


def plot_stability(omegas, max_real, onsets, title: str, path: str,
                   ylabel: str = "max Re(eigenvalue) [1/s]") -> None:
    """A growth rate over speed (default: the largest real part of the closed-loop eigenvalues,
    1/s; ``ylabel`` names another, e.g. a Floquet exponent or ``fs ln max|z|``), onsets marked."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(omegas, max_real, "b-", lw=1.2)
    ax.axhline(0.0, color="k", lw=0.6)
    for w in onsets:
        ax.axvline(w, color="r", ls="--", lw=0.8)
        ax.text(w, ax.get_ylim()[1] * 0.9, f" {w:.3f} rad/s", color="r", fontsize=8)
    ax.set_xlabel("Rotor speed Omega [rad/s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


VERDICT_COLOURS = {"stable": "tab:green", "unstable": "tab:red", "touchdown": "tab:orange",
                   "undetermined": "0.6"}
"""The colour of each verdict (:attr:`rotorjax.Metrics.verdict`) in the sweep's verdict panel."""


def _evenly_spaced(values) -> bool:
    """Whether ``values`` (1-d) are evenly spaced (a linear axis draws them faithfully)."""
    v = np.asarray(values, dtype=float)
    if v.size < 3:
        return True
    d = np.diff(v)
    return bool(np.allclose(d, d[0], rtol=1e-6, atol=0.0))


def _axis(ax, which: str, values, label: str):
    """Positions of ``values`` on the ``which`` ("x"/"y") axis of ``ax``, labelled ``label``: the
    values themselves where evenly spaced, else 0, 1, 2, ... with the values as tick labels (a
    list grid such as ``0,500,5000``: evenly spaced categories, not a linear axis)."""
    v = np.asarray(values, dtype=float)
    set_label = ax.set_xlabel if which == "x" else ax.set_ylabel
    if _evenly_spaced(v):
        set_label(label)
        return v
    pos = np.arange(v.size, dtype=float)
    (ax.set_xticks if which == "x" else ax.set_yticks)(pos, [f"{x:g}" for x in v])
    set_label(label + " (list: categories)")
    return pos


def plot_sweep(grid: dict, arrays: dict, onset_speeds, title: str, path: str, units: dict | None = None):
    """Maps of a time-domain sweep: verdict, final amplitude (mm) and settling time (s).

    ``grid``: ``{name: 1-d values}`` in CLI units, ``omega`` first; ``arrays``: the sweep's
    arrays with the grid's shape: ``verdict`` (str, :attr:`rotorjax.Metrics.verdict`; where
    absent, named from ``unstable``, ``determined`` and ``touched`` by
    :func:`rotorjax.metrics.verdict_names`), ``final_amplitude`` (m), ``settling_time`` (s);
    ``units``: ``{name: unit}`` of the axes shown (``omega`` rad/s by default). One axis:
    curves over Omega; two or more: maps over (Omega, second axis) at the first index of any
    further axes (named in the title). The verdict panel colours each point by its verdict
    (:data:`VERDICT_COLOURS`) with a legend of the verdicts present. An axis whose values are
    not evenly spaced (a list grid) is drawn as evenly spaced categories labelled with the
    values. The linear onset speeds (rad/s) are drawn as dashed lines on a linear Omega axis
    (on a categorical one, their position between the neighbouring grid speeds).
    """
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    from .metrics import verdict_names

    plt = _pyplot()
    names = list(grid)
    units = {"omega": "rad/s", **(units or {})}
    w = np.asarray(grid[names[0]], dtype=float)
    if "verdict" in arrays:
        verdict = np.asarray(arrays["verdict"]).astype(str)
    else:
        verdict = verdict_names(arrays["unstable"], arrays["determined"], arrays.get("touched", False))
    final = np.asarray(arrays["final_amplitude"], dtype=float) * 1e3
    settle = np.asarray(arrays["settling_time"], dtype=float)
    while verdict.ndim > 2:
        verdict, final, settle = verdict[..., 0], final[..., 0], settle[..., 0]
    order = [v for v in VERDICT_COLOURS if (verdict == v).any()] + sorted(set(verdict.ravel()) - set(VERDICT_COLOURS))
    code = np.vectorize(order.index, otypes=[float])(verdict) if verdict.size else verdict.astype(float)
    colours = [VERDICT_COLOURS.get(v, "k") for v in order]

    def axis_label(n):
        return f"{n}, {units[n]}" if units.get(n) else n

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for k, ax in enumerate(axes):
        x = _axis(ax, "x", w, "Omega, rad/s")
        if verdict.ndim == 1:
            if k == 0:
                for v, c in zip(order, colours):
                    sel = verdict == v
                    ax.plot(x[sel], np.zeros(sel.sum()), "s", color=c, ms=9, label=v)
                ax.set_yticks([])
                ax.legend(loc="upper right", fontsize=8, title="verdict", title_fontsize=8)
            else:
                data = final if k == 1 else settle
                ax.plot(x, data, ".-")
                ax.set_ylabel("final amplitude, mm" if k == 1 else "settling time, s")
        else:
            y = _axis(ax, "y", np.asarray(grid[names[1]], dtype=float), axis_label(names[1]))
            if k == 0:
                cmap = ListedColormap(colours)
                norm = BoundaryNorm(np.arange(len(order) + 1) - 0.5, len(order))
                ax.pcolormesh(x, y, code.T, shading="nearest", cmap=cmap, norm=norm)
                ax.legend(handles=[Patch(color=c, label=v) for v, c in zip(order, colours)], loc="upper right",
                          fontsize=8, title="verdict", title_fontsize=8, framealpha=0.85)
            else:
                data = final if k == 1 else settle
                if np.isfinite(data).any():
                    mesh = ax.pcolormesh(x, y, data.T, shading="nearest")
                    fig.colorbar(mesh, ax=ax, label="final amplitude, mm" if k == 1 else "settling time, s")
                else:  # e.g. every run reached the gap: nothing to colour
                    ax.set_xlim(x[0] - 0.5 * (x[1] - x[0] if x.size > 1 else 1), x[-1] + 0.5 * (x[-1] - x[-2] if x.size > 1 else 1))
                    ax.text(0.5, 0.5, "undefined at every point", transform=ax.transAxes, ha="center", va="center",
                            fontsize=9, color="0.4")
        for s in onset_speeds or []:
            if _evenly_spaced(w):
                ax.axvline(s, color="k", ls="--", lw=1)
            elif np.all(np.diff(w) > 0) and w[0] <= s <= w[-1]:
                ax.axvline(np.interp(s, w, x), color="k", ls="--", lw=1)
    axes[0].set_title("verdict", fontsize=9)
    axes[1].set_title("final amplitude", fontsize=9)
    axes[2].set_title("settling time (blank: not settled)", fontsize=9)
    fixed = ", ".join(f"{n} = {np.asarray(grid[n])[0]:g}" + (f" {units[n]}" if units.get(n) else "") for n in names[2:])
    fig.suptitle(title + (f" at {fixed}" if fixed else "") + ("  (dashed: linear onset speed)" if onset_speeds else ""),
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_stability_map(omegas, values, max_real, onsets, name: str, title: str, path: str, unit: str = ""):
    """Heat map of the max real part (1/s) over (Omega, ``name``) with the onset curve; ``unit``:
    the parameter's unit for the axis label (its :class:`rotorjax.params.ParamSpec` unit;
    "-" or "" for a dimensionless one)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    mr = np.asarray(max_real)
    lim = float(np.max(np.abs(mr))) or 1.0
    mesh = ax.pcolormesh(omegas, values, mr.T, shading="auto", cmap="RdBu_r", vmin=-lim, vmax=lim)
    fig.colorbar(mesh, ax=ax, label="max real part, 1/s")
    pts = [(s, v) for v, o in zip(values, onsets) for s in o]
    if pts:
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "k.-", lw=1, label="onset speed")
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel("Omega, rad/s")
    ax.set_ylabel(f"{name}, {unit}" if unit not in ("", "-") else f"{name} (dimensionless)")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_campbell(cd, title: str, path: str):
    """Campbell diagram (PNG at ``path``): tracked natural frequencies (rad/s) vs spin speed.

    One line per tracked mode, markers by whirl (^ forward, v backward, o planar), each whirl
    present named once in the legend; the excitation lines ``h x Omega`` and the critical
    speeds of ``cd`` (a :class:`rotorjax.fem.CampbellDiagram`) circled. The markers are coloured
    by the logarithmic decrement (diverging about 0, with a colour bar) only where it varies
    over the diagram; a diagram of one damping (e.g. an undamped rotor) is drawn in one colour
    and says its log decrement in the legend."""
    plt = _pyplot()
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    s = np.asarray(cd.speeds)
    f = np.asarray(cd.frequencies)
    ld = np.asarray(cd.log_decrements)
    whirl = np.asarray(cd.whirl)
    finite = ld[np.isfinite(ld)]
    span = float(np.max(np.abs(finite))) if finite.size else 0.0
    varies = finite.size > 1 and float(np.ptp(finite)) > 1e-9 * max(span, 1e-300)
    norm = TwoSlopeNorm(vcenter=0.0, vmin=-span, vmax=span) if varies and span > 0 else None
    markers = {"forward": "^", "backward": "v", "planar": "o"}
    present = [w for w in markers if (whirl == w).any()]
    sc = None
    for i in range(f.shape[1]):
        ax.plot(s, f[:, i], "-", color="0.75", lw=0.8, zorder=1)
        for w in present:
            mask = whirl[:, i] == w
            if not mask.any():
                continue
            if norm is not None:
                sc = ax.scatter(s[mask], f[mask, i], c=ld[mask, i], cmap="coolwarm_r", norm=norm, marker=markers[w],
                                s=14, zorder=2)
            else:
                ax.scatter(s[mask], f[mask, i], color="tab:blue", marker=markers[w], s=14, zorder=2)
    handles = [Line2D([], [], ls="none", marker=markers[w], color="0.35" if norm is not None else "tab:blue",
                      label=f"{w} whirl") for w in present]
    top = np.nanmax(f) * 1.05 if np.isfinite(f).any() else 1.0
    for h in cd.harmonics:
        handles += ax.plot(s, h * s, "k--", lw=0.8, label=f"{h:g}x spin")
    if len(cd.critical_speeds):
        for c in cd.critical_speeds:
            ax.plot([c.speed], [c.frequency], "ko", mfc="none", ms=8, zorder=3)
        handles.append(Line2D([], [], ls="none", marker="o", mfc="none", color="k", ms=8, label="critical speed"))
    ax.set_ylim(0.0, top)
    ax.set_xlabel("spin speed, rad/s")
    ax.set_ylabel("natural frequency, rad/s")
    ax.set_title(f"Campbell diagram: {title}", fontsize=10)
    if sc is not None:
        fig.colorbar(sc, ax=ax, label="log decrement (negative: unstable)")
    elif finite.size:
        handles.append(Line2D([], [], ls="none", label=f"log decrement {finite[0]:.3g} throughout"))
    ax.legend(handles=handles, fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_loss_history(history, title: str, path: str) -> None:
    """PNG at ``path`` of the tuning loss per optimiser step (``history`` (steps,), log scale)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogy(np.asarray(history), "o-")
    ax.set_xlabel("Adam step")
    ax.set_ylabel("loss J")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
