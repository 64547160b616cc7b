"""Measured displacement records: several runs (records) of one rotor, each at its own constant
speed, as a table with the columns ``record``, ``t`` (s), ``omega`` (rad/s) and one column per
displacement signal of the model (m, named as ``rotorjax params MODEL`` lists them)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

RESERVED = ("record", "t", "omega")
"""The columns every record table has beside the displacement signals."""


@dataclass(frozen=True)
class Records:
    """Measured records of one rotor (numpy, SI units).

    Parameters
    ----------
    ids : the records' names, in order of first appearance (R,).
    omega : (R,) rad/s, each record's constant rotor speed.
    t : tuple of R arrays (N_r,), s: each record's sample times (strictly increasing, >= 0;
        ``t = 0`` is the start of the run, where the initial state holds and the imbalance's
        phase is counted from).
    signals : tuple of R arrays (N_r, k), m: the displacement signals at the sample times.
    labels : (k,) the signals' names, in the order of the plant's ``displacement_labels``.
    """

    ids: tuple
    omega: np.ndarray
    t: tuple
    signals: tuple
    labels: tuple

    def __post_init__(self):
        R = len(self.ids)
        if R == 0:
            raise ValueError("records: no record given")
        if not (len(self.t) == len(self.signals) == np.shape(self.omega)[0] == R):
            raise ValueError("records: ids, omega, t and signals must have one entry per record")
        for rid, w, t, d in zip(self.ids, self.omega, self.t, self.signals):
            if not math.isfinite(float(w)) or float(w) < 0:
                raise ValueError(f"records: record {rid}: omega must be finite and >= 0 rad/s, got {float(w)!r}")
            if t.ndim != 1 or t.size < 1:
                raise ValueError(f"records: record {rid} has no samples")
            if d.shape != (t.size, len(self.labels)):
                raise ValueError(f"records: record {rid}: signals must have shape ({t.size}, {len(self.labels)})")
            if not (np.all(np.isfinite(t)) and np.all(np.isfinite(d))):
                raise ValueError(f"records: record {rid} holds a value that is not finite")
            if t[0] < 0 or np.any(np.diff(t) <= 0):
                raise ValueError(f"records: record {rid}: t must be >= 0 s and strictly increasing")

    @property
    def n_samples(self) -> int:
        """Samples over all records (each with ``k`` signals)."""
        return int(sum(t.size for t in self.t))

    def padded(self):
        """``(t (R, N), y (R, N, k), mask (R, N))``: the records padded to the longest one's
        ``N`` samples (times repeated at the record's last sample, signals zero, mask False), for
        one vmapped solve over the records."""
        N = max(t.size for t in self.t)
        R, k = len(self.ids), len(self.labels)
        T, Y, M = np.zeros((R, N)), np.zeros((R, N, k)), np.zeros((R, N), dtype=bool)
        for r, (t, d) in enumerate(zip(self.t, self.signals)):
            n = t.size
            T[r, :n], T[r, n:] = t, t[-1]
            Y[r, :n] = d
            M[r, :n] = True
        return T, Y, M


def records_from_columns(columns: dict, labels, where: str = "records") -> Records:
    """:class:`Records` from a table ``{column name: (n,) array}`` with the columns
    :data:`RESERVED` and one per name in ``labels`` (the plant's displacement signals, m).

    Rows are grouped by ``record`` (in order of first appearance) and sorted by ``t`` within a
    record. ``ValueError`` for a missing or unknown column, a record whose ``omega`` is not
    constant, repeated times, or values that are not finite. ``where``: the source named in
    the messages (a file name)."""
    labels = tuple(labels)
    names = tuple(columns)
    missing = [c for c in (*RESERVED, *labels) if c not in names]
    if missing:
        raise ValueError(f"{where}: missing column {missing[0]!r} (the columns are record, t, omega and the "
                         f"displacement signals {', '.join(labels)}, m)")
    unknown = [c for c in names if c not in (*RESERVED, *labels)]
    if unknown:
        raise ValueError(f"{where}: unknown column {unknown[0]!r} (the model's displacement signals are "
                         f"{', '.join(labels)})")
    record = np.asarray(columns["record"]).reshape(-1)
    n = record.size
    values = {}
    for c in ("t", "omega", *labels):
        try:
            v = np.asarray(columns[c], dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError(f"{where}: column {c!r} must hold numbers") from None
        if v.size != n:
            raise ValueError(f"{where}: column {c!r} has {v.size} rows, column 'record' {n}")
        values[c] = v
    ids = tuple(dict.fromkeys(str(r) for r in record))
    key = np.array([str(r) for r in record])
    omega, ts, sig = [], [], []
    for rid in ids:
        rows = key == rid
        w = values["omega"][rows]
        if not np.all(w == w[0]):
            raise ValueError(f"{where}: record {rid}: omega must be constant within a record, got "
                             f"{w.min():g} ... {w.max():g} rad/s")
        order = np.argsort(values["t"][rows], kind="stable")
        ts.append(values["t"][rows][order])
        sig.append(np.stack([values[c][rows][order] for c in labels], axis=1))
        omega.append(float(w[0]))
    return Records(ids, np.asarray(omega), tuple(ts), tuple(sig), labels)


def load_records(path: str, labels) -> Records:
    """The records of a CSV file (a header line with the column names, then one row per sample;
    ``record`` may be a name or a number) or of an ``.npz`` file (one array per column), for a
    plant with the displacement signals ``labels`` (:func:`records_from_columns`)."""
    name = os.fspath(path)
    if name.endswith(".npz"):
        with np.load(name, allow_pickle=False) as data:
            columns = {k: data[k] for k in data.files}
    else:
        with open(name, newline="") as fh:
            import csv

            rows = [row for row in csv.reader(fh) if row and any(c.strip() for c in row)]
        if not rows:
            raise ValueError(f"{name}: empty file (expected a header line: record,t,omega,{','.join(labels)})")
        header = [h.strip() for h in rows[0]]
        if len(set(header)) != len(header):
            raise ValueError(f"{name}: repeated column names in the header")
        body = rows[1:]
        for i, row in enumerate(body, start=2):
            if len(row) != len(header):
                raise ValueError(f"{name}: line {i} has {len(row)} values, the header {len(header)}")
        columns = {h: [row[j].strip() for row in body] for j, h in enumerate(header)}
    return records_from_columns(columns, labels, name)


def write_records_csv(path: str, records: Records) -> None:
    """Write ``records`` as the CSV :func:`load_records` reads (values with 17 significant digits)."""
    with open(os.fspath(path), "w") as fh:
        fh.write(",".join((*RESERVED, *records.labels)) + "\n")
        for rid, w, t, d in zip(records.ids, records.omega, records.t, records.signals):
            for k in range(t.size):
                row = [str(rid), repr(float(t[k])), repr(float(w))] + [repr(float(v)) for v in d[k]]
                fh.write(",".join(row) + "\n")
