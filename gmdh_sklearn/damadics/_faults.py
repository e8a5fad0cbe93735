"""The 19 DAMADICS faults: metadata, DGen modes and FGen schedules.

The fault table (groups, ranges, directions, the modes the data generator
DGen defines) and the fault generator FGen follow DABLib v1.22 [1]_, the
names the benchmark definition [2]_. The physical effect of each fault is
implemented in :mod:`._actuator`; this module only describes the faults and
turns schedules into signed fault values. :mod:`._tables` lays Table 2 out
from this table, it has none of its own.

{references_dablib_bartys2006}
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from .._docs import fill_text

__doc__ = fill_text(__doc__)

__all__ = [
    "FAULTS",
    "MODES",
    "FaultInfo",
    "FaultSchedule",
    "fault_info",
]

#: DGen modes: name -> (maximum strength fs_max, ramp duration of FGen in s).
#: The incipient ramp duration depends on the fault (short/medium/long),
#: see :attr:`FaultInfo.t_fd`.
MODES = {
    "small": 0.25,
    "medium": 0.5,
    "big": 0.75,
    "incipient": 1.0,
}

_ABRUPT_T_HOR = 1500.0
#: incipient class -> (ramp duration t_fd, benchmark horizon t_hor) [code PICalc]
_INCIPIENT = {
    "short": (900.0, 2400.0),
    "medium": (3600.0, 5100.0),
    "long": (86400.0, 85500.0),
}


@dataclass(frozen=True)
class FaultInfo:
    """Metadata of one DAMADICS fault (DABLib v1.22 fault table).

    Attributes
    ----------
    id : int
        Fault number, 1..19.
    group : str
        ``"valve"``, ``"servomotor"``, ``"positioner"`` or ``"external"``.
    name : str
        Name in the DAMADICS benchmark definition (e.g. ``"Valve clogging"``).
    meaning : str
        Physical meaning of the fault.
    nature : str
        Primary nature in the manual (``"abrupt"``, ``"slow"``, ``"rapid"``).
    range : tuple of float
        Valid interval of the *signed* fault value ``f = direction * fs``.
    direction : int
        Direction ``fd`` (+1 or -1) that DGen uses for this fault.
    modes : tuple of str
        DGen modes defined for this fault, a subset of
        ``("small", "medium", "big", "incipient")``.
    incipient : str or None
        ``"short"`` (900 s ramp), ``"medium"`` (3600 s) or ``"long"``
        (86 400 s) when an incipient mode is defined, else ``None``.
    effect : str
        What the fault changes in the model (DABLib v1.22 code).
    """

    id: int
    group: str
    name: str
    meaning: str
    nature: str
    range: tuple
    direction: int
    modes: tuple
    incipient: str | None
    effect: str

    @property
    def t_fd(self):
        """Duration of the DGen incipient ramp in seconds (None if undefined)."""
        if self.incipient is None:
            return None
        return _INCIPIENT[self.incipient][0]

    def t_hor(self, mode):
        """Benchmark horizon t_hor (s) of a Step-I scenario of this fault."""
        self.check_mode(mode)
        if mode == "incipient":
            return _INCIPIENT[self.incipient][1]
        return _ABRUPT_T_HOR

    def check_mode(self, mode):
        """Raise ValueError unless DGen defines ``mode`` for this fault."""
        if mode not in MODES:
            raise ValueError(
                f"unknown mode {mode!r}; valid modes are {sorted(MODES)}"
            )
        if mode not in self.modes:
            raise ValueError(
                f"DGen does not define mode {mode!r} for fault f{self.id} "
                f"({self.name}); valid modes for f{self.id}: {list(self.modes)}. "
                "Pass a FaultSchedule or a per-sample strength array to "
                "simulate() for other modes."
            )


#: The signed value ranges of the table's ``range`` column.
_RANGES = {"0..1": (0.0, 1.0), "-1..1": (-1.0, 1.0)}


def _read_fault_table():
    """The fault table ``faults.tsv`` (data beside this module) as FaultInfo.

    One row per fault, tab-separated; ``modes`` lists the DGen modes by
    name, an empty ``incipient`` means none.
    """
    text = resources.files(__package__).joinpath("faults.tsv").read_text("utf-8")
    table = {}
    for row in csv.DictReader(io.StringIO(text), delimiter="\t"):
        info = FaultInfo(
            id=int(row["id"]),
            group=row["group"],
            name=row["name"],
            meaning=row["meaning"],
            nature=row["nature"],
            range=_RANGES[row["range"]],
            direction=int(row["direction"]),
            modes=tuple(row["modes"].split()),
            incipient=row["incipient"] or None,
            effect=row["effect"],
        )
        table[info.id] = info
    return table


#: The 19 faults by number (DABLib v1.22's fault table, ``faults.tsv``).
FAULTS = _read_fault_table()


def fault_info(fault):
    """Metadata of one fault.

    Parameters
    ----------
    fault : int or str
        Fault number 1..19, or a name like ``"f13"``.

    Returns
    -------
    FaultInfo

    Raises
    ------
    ValueError
        If ``fault`` is not one of f1..f19.

    Examples
    --------
    >>> from gmdh_sklearn.damadics import fault_info
    >>> info = fault_info(13)
    >>> info.group, info.modes, info.t_fd
    ('positioner', ('small', 'medium', 'big', 'incipient'), 900.0)
    """
    return FAULTS[_fault_id(fault)]


def _fault_id(fault):
    """Normalise a fault designation (13, "f13", "F13") to an int 1..19."""
    fid = None
    if isinstance(fault, str):
        s = fault.strip().lower()
        if s.startswith("f"):
            s = s[1:]
        if s.isdigit():
            fid = int(s)
    elif isinstance(fault, (int, np.integer)) and not isinstance(fault, bool):
        fid = int(fault)
    if fid not in FAULTS:
        raise ValueError(
            f"unknown fault {fault!r}; valid faults are 1..19 (or 'f1'..'f19')"
        )
    return fid


@dataclass(frozen=True)
class FaultSchedule:
    """Fault-strength schedule of the DABLib v1.22 fault generator FGen.

    The signed fault value at time ``t`` (seconds) is::

        f(t) = direction * min(strength, (t - t_from) / t_fd)   for t_from <= t < t_to
        f(t) = 0                                                 otherwise

    with ``t_fd = 0`` meaning an abrupt step to ``strength``. It is evaluated at
    every 2.5-ms integration step of the simulator, like FGen.

    Parameters
    ----------
    strength : float
        Maximum strength ``fs_max`` in [0, 1].
    direction : {1, -1}, default=1
        Direction ``fd``. DGen fixes it per fault (:attr:`FaultInfo.direction`).
    t_from : float, default=900.0
        Fault start in seconds.
    t_fd : float, default=0.0
        Ramp duration in seconds (time from 0 to full strength 1); 0 = abrupt.
    t_to : float, default=inf
        Fault end in seconds (exclusive).

    Examples
    --------
    >>> from gmdh_sklearn.damadics import FaultSchedule
    >>> s = FaultSchedule(1.0, t_from=900.0, t_fd=900.0)
    >>> s.value([0, 900, 1350, 2000]).tolist()
    [0.0, 0.0, 0.5, 1.0]
    """

    strength: float
    direction: int = 1
    t_from: float = 900.0
    t_fd: float = 0.0
    t_to: float = math.inf

    def __post_init__(self):
        for name in ("strength", "t_from", "t_fd", "t_to"):
            v = getattr(self, name)
            if not isinstance(v, (int, float, np.integer, np.floating)) or (
                isinstance(v, bool)
            ):
                raise ValueError(f"FaultSchedule.{name} must be a number, got {v!r}")
            if math.isnan(v):
                raise ValueError(f"FaultSchedule.{name} must not be NaN")
        if not 0.0 <= self.strength <= 1.0:
            raise ValueError(
                f"fault strength must lie in [0, 1], got {self.strength!r}"
            )
        if self.direction not in (1, -1):
            raise ValueError(
                f"fault direction must be +1 or -1, got {self.direction!r}"
            )
        if self.t_fd < 0 or math.isinf(self.t_fd):
            raise ValueError(f"t_fd must be finite and >= 0, got {self.t_fd!r}")
        if self.t_from < 0 or math.isinf(self.t_from):
            raise ValueError(f"t_from must be finite and >= 0, got {self.t_from!r}")
        if self.t_to <= self.t_from:
            raise ValueError(
                f"t_to ({self.t_to!r}) must be greater than t_from ({self.t_from!r})"
            )

    @property
    def rate(self):
        """Ramp rate 1/t_fd in 1/s (inf for an abrupt fault)."""
        return math.inf if self.t_fd == 0 else 1.0 / self.t_fd

    def value(self, t):
        """Signed fault value at times ``t`` (seconds), as a float array."""
        t = np.asarray(t, dtype=float)
        active = (t >= self.t_from) & (t < self.t_to)
        if self.t_fd == 0:
            mag = np.full(t.shape, float(self.strength))
        else:
            mag = np.minimum(self.strength, (t - self.t_from) / self.t_fd)
        return np.where(active, self.direction * mag, 0.0)

    def _params(self):
        """Parameter row of the compiled kernel: mode 1 = analytic FGen."""
        return (1.0, float(self.direction), float(self.t_from), float(self.t_to),
                float(self.strength), float(self.rate))


def _check_values(fid, values):
    """Validate a per-sample signed fault-value array for fault ``fid``."""
    lo, hi = FAULTS[fid].range
    if not np.all(np.isfinite(values)):
        raise ValueError(f"fault f{fid} strength array contains NaN or inf")
    bad = (values < lo) | (values > hi)
    if np.any(bad):
        raise ValueError(
            f"fault f{fid} value {values[bad][0]!r} outside its range "
            f"[{lo}, {hi}] (signed value f = direction * strength)"
        )
