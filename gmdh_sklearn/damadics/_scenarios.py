"""Simulation front end: inputs, faults, transducers, scenarios -> DataFrames.

Builds the kernel arguments of :func:`._actuator._advance` from user-facing
objects, runs it in blocks of simulated time (bounded memory, progress
reports), and applies the transducers and the measurement noise of DABLib
(MODEL.md §3.7) to the recorded 1-s samples.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from numbers import Real

import numpy as np
import pandas as pd
from joblib import Parallel, delayed, effective_n_jobs

from . import _actuator as _act
from ._faults import (
    FAULTS,
    MODES,
    FaultSchedule,
    _check_values,
    _fault_id,
)

__all__ = [
    "NOISE_STD",
    "LongSimulationWarning",
    "Scenario",
    "dgen_inputs",
    "fault_free_record",
    "run_scenario",
    "run_scenarios",
    "simulate",
    "simulate_tank_loop",
    "step1_scenarios",
]

#: Standard deviation of the measurement noise of every DABLib transducer at
#: the 1-s samples (band-limited white noise, Cov 5e-9, Ts 2.5 ms).
NOISE_STD = math.sqrt(5e-9 / 0.0025)
_SINE_50HZ = 0.0025  # amplitude of the 50 Hz part of the transducer noise

#: Sensor-noise sigmas (normalised units) measured on one hour of the real
#: actuator at the sugar factory (std of first differences / sqrt 2): 35x and
#: 17x DABLib's on F and X; the inputs keep DABLib's level. Pass as
#: ``noise=PLANT_NOISE`` to any simulator function.
PLANT_NOISE = {"F": 0.05, "X": 0.025}

#: Measured signals of a run (the basic DAMADICS set), as a detector sees them.
SIGNALS = ["CV", "P1", "P2", "T1", "X", "F"]


def _check_noise(noise):
    """``True``/``False``, or ``{measurement: sigma}`` (others: NOISE_STD)."""
    if isinstance(noise, (bool, np.bool_)):
        return bool(noise)
    if isinstance(noise, dict):
        bad = sorted(set(noise) - set(MEASURED_COLUMNS) - {"L"})
        if bad:
            raise ValueError(
                f"noise names unknown measurement(s) {bad}; use "
                f"{list(MEASURED_COLUMNS)} (the others keep NOISE_STD)."
            )
        out = {}
        for k, v in noise.items():
            v = float(v)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(
                    f"noise[{k!r}] must be a finite sigma >= 0, got {v!r}."
                )
            out[k] = v
        return out
    raise ValueError(
        "noise must be True, False or a dict {measurement: sigma} (normalised "
        f"units, e.g. PLANT_NOISE), got {noise!r}."
    )

INPUT_COLUMNS = ("CV", "P1", "P2", "T1")
MEASURED_COLUMNS = ("CV", "P1", "P2", "T1", "X", "F")
#: physical span of each normalised measurement (MODEL §2.1)
SPANS = {"CV": 1.0, "P1": 4e6, "P2": 4e6, "T1": 200.0, "X": _act.L, "F": 40.0,
         "L": 2.0}

#: DGen input signals (MODEL §5.1): offset, amplitude, angular frequency, phase
#: of CV [-], P1 [Pa], P2 [Pa], T1 [degC].
DGEN_SINES = np.array([
    [0.5, 0.25, 2 * math.pi * 0.01, 0.0],
    [3.5e6, 175000.0, 2 * math.pi * 0.1, 0.0],
    [2.6e6, 26000.0, 2.0, 0.0],
    [43.0, 0.0, 0.0, 0.0],
])

_BLOCK_S = 500  # seconds of simulated time per kernel call
#: Runs longer than this (simulated s) time their second block and, when the
#: whole run is estimated to take more than _LONG_WALL_S of wall clock, warn
#: once with the estimate (the first block may include numba's compilation).
_LONG_S = 3600
_MAX_DURATION_S = 10**8  # the raw record alone takes ~10 GB
_LONG_WALL_S = 60.0
_PROGRESS_EVERY_S = 5.0  # wall seconds between two verbose progress lines


class LongSimulationWarning(UserWarning):
    """A simulation is estimated to take long (see :func:`simulate`)."""


def _estimate_line(label, n_max, rate):
    """One line: what is simulated, how long it will take, what to do."""
    wall = n_max / rate
    when = (
        f"{wall:.0f} s" if wall < 90
        else f"{wall / 60:.0f} min" if wall < 5400
        else f"{wall / 3600:.1f} h"
    )
    return (
        f"{label}: {n_max:,} s ({n_max / 86400:.1f} days) of actuator time take "
        f"about {when} of wall clock at the measured {rate:,.0f} simulated s per "
        "s; pass verbose=True for progress, or simulate a shorter duration_s"
    )


# -----------------------------------------------------------------------------
# validation helpers
# -----------------------------------------------------------------------------
def _check_duration(duration_s):
    if isinstance(duration_s, bool) or not isinstance(
        duration_s, (int, float, np.integer, np.floating)
    ):
        raise ValueError(f"duration_s must be a number of seconds, got {duration_s!r}")
    # a Python int may exceed what numpy's isfinite takes: it is finite
    finite = isinstance(duration_s, int) or math.isfinite(duration_s)
    if not finite or duration_s < 1:
        raise ValueError(
            f"duration_s must be a finite number of seconds >= 1, got {duration_s!r}"
        )
    if duration_s != int(duration_s):
        raise ValueError(
            f"duration_s must be a whole number of seconds, got {duration_s!r}"
        )
    if duration_s > _MAX_DURATION_S:
        raise ValueError(
            f"duration_s={int(duration_s):,} s is more than the {_MAX_DURATION_S:,} s "
            "(3.2 years; ~100 bytes of record per second) one run may hold; "
            "simulate the record in pieces"
        )
    return int(duration_s)


def _seed_sequence(random_state):
    """A SeedSequence from None, an int, a SeedSequence or a numpy generator."""
    if random_state is None or isinstance(random_state, (int, np.integer)):
        if random_state is not None and random_state < 0:
            raise ValueError(f"random_state must be >= 0, got {random_state!r}")
        return np.random.SeedSequence(random_state)
    if isinstance(random_state, np.random.SeedSequence):
        return random_state
    if isinstance(random_state, np.random.Generator):
        return np.random.SeedSequence(int(random_state.integers(2**63)))
    if isinstance(random_state, np.random.RandomState):
        return np.random.SeedSequence(int(random_state.randint(2**31)))
    raise ValueError(
        "random_state must be None, a non-negative int, a numpy Generator, "
        f"RandomState or SeedSequence; got {random_state!r}"
    )


# noise streams of one run, one per transducer (DABLib: one seed per transducer)
_NOISE_STREAMS = ("CV", "X", "F", "P1", "P2", "T1", "L")


def _child(seed_seq, i):
    """Deterministic child ``i`` of a SeedSequence (``spawn`` is stateful)."""
    return np.random.SeedSequence(seed_seq.entropy,
                                  spawn_key=(*seed_seq.spawn_key, i))


def _noise_generators(seed_seq):
    return {name: np.random.default_rng(_child(seed_seq, i))
            for i, name in enumerate(_NOISE_STREAMS)}


def _parse_faults(faults, n):
    """Fault spec -> dict fid -> FaultSchedule or float array of length n."""
    if faults is None:
        return {}
    if isinstance(faults, Scenario):
        return {faults.fault: faults.schedule}
    if not isinstance(faults, Mapping):
        raise ValueError(
            "faults must be None, a Scenario, or a mapping fault id (1..19) -> "
            "FaultSchedule / per-sample signed fault values; got "
            f"{type(faults).__name__}"
        )
    out = {}
    for key, spec in faults.items():
        fid = _fault_id(key)
        if fid in out:
            raise ValueError(f"fault f{fid} given twice")
        if isinstance(spec, FaultSchedule):
            signed = spec.direction * spec.strength
            lo, hi = FAULTS[fid].range
            if not lo <= signed <= hi:
                raise ValueError(
                    f"fault f{fid}: direction*strength = {signed} outside its "
                    f"range [{lo}, {hi}]"
                )
            out[fid] = spec
        elif isinstance(spec, Scenario):
            raise ValueError("pass a Scenario itself as faults=, not inside a mapping")
        else:
            arr = np.asarray(spec, dtype=float)
            if arr.ndim == 0:
                arr = np.full(n, float(arr))
            if arr.ndim != 1 or arr.shape[0] != n:
                raise ValueError(
                    f"fault f{fid}: per-sample values must be a scalar or a 1-D array "
                    f"of length {n} (one signed value per 1-s sample); got shape "
                    f"{arr.shape}"
                )
            _check_values(fid, arr)
            out[fid] = arr.copy()
    return out


def _fault_columns(fault_specs, n, index):
    """The `fault`, `fault_strength` (and per-fault) columns of the output."""
    t = np.arange(n, dtype=float)
    vals = {}
    for fid in sorted(fault_specs):
        spec = fault_specs[fid]
        vals[fid] = spec.value(t) if isinstance(spec, FaultSchedule) else spec
    fault = np.zeros(n, dtype=np.int64)
    strength = np.zeros(n)
    for fid in sorted(vals, reverse=True):  # lowest active id wins
        act = vals[fid] != 0
        fault[act] = fid
        strength[act] = vals[fid][act]
    cols = {"fault": pd.Series(fault, index=index),
            "fault_strength": pd.Series(strength, index=index)}
    if len(vals) > 1:
        for fid, v in vals.items():
            cols[f"f{fid}"] = pd.Series(v, index=index)
    return cols


# -----------------------------------------------------------------------------
# kernel driver
# -----------------------------------------------------------------------------
def _lane_arrays(lane_faults, n_max):
    """Kernel fault tables for a list of per-lane fault dicts."""
    n_lanes = len(lane_faults)
    fpar = np.zeros((n_lanes, 20, 6))
    fidx = np.zeros((n_lanes, 19), dtype=np.int64)
    nfault = np.zeros(n_lanes, dtype=np.int64)
    rows = []
    for ln, specs in enumerate(lane_faults):
        for j, fid in enumerate(sorted(specs)):
            spec = specs[fid]
            fidx[ln, j] = fid
            if isinstance(spec, FaultSchedule):
                fpar[ln, fid] = spec._params()
            else:
                fpar[ln, fid, 0] = 2.0
                fpar[ln, fid, 1] = len(rows)
                rows.append(spec)
        nfault[ln] = len(specs)
    if rows:
        farr = np.zeros((len(rows), n_max))
        for i, r in enumerate(rows):
            farr[i, : r.shape[0]] = r
    else:
        farr = np.zeros((1, 1))
    return fpar, fidx, nfault, farr


def _run_kernel(in_mode, u_in, sines, lane_faults, n_samples, cv_gens,
                cv_row, noise, process=0, setpoint=0.5, h0=0.9, verbose=False,
                label="simulation", estimate=0):
    """Integrate all lanes; returns the raw records (n_lanes, n_max, N_REC)."""
    n_samples = np.asarray(n_samples, dtype=np.int64)
    n_lanes = n_samples.shape[0]
    n_max = int(n_samples.max())
    fpar, fidx, nfault, farr = _lane_arrays(lane_faults, n_max)
    state = _act.initial_state(n_lanes, h0=h0)
    rec = np.zeros((n_lanes, n_max, _act.N_REC))
    tank = np.array([setpoint, 0.0])
    n_rows = len(cv_gens)
    spb = _act.STEPS_PER_S
    t_start = t_block = t_printed = time.perf_counter()
    for s0 in range(0, n_max, _BLOCK_S):
        s1 = min(n_max, s0 + _BLOCK_S)
        k0, k1 = s0 * spb, s1 * spb
        if noise:
            k = np.arange(k0, k1)
            sine = _SINE_50HZ * np.sin(np.pi * 0.25 * (k % 8))
            cv_noise = np.zeros((n_rows, k1 - k0))
            # only rows of lanes still running: finished lanes need no noise
            for r in np.unique(cv_row[n_samples > s0]):
                cv_noise[r] = cv_gens[r].normal(0.0, NOISE_STD, k1 - k0) + sine
        else:
            cv_noise = np.zeros((1, k1 - k0))
        _act._advance(state, k0, k1, in_mode, u_in, sines, fpar, fidx, nfault,
                      farr, cv_noise, cv_row if noise else np.zeros_like(cv_row),
                      n_samples, process, tank, rec, _act.TABLES)
        now = time.perf_counter()
        # estimate: 0 = none, else the stack level of the user's call
        if estimate and n_max > _LONG_S and s0 == _BLOCK_S:
            rate = (s1 - s0) / max(now - t_block, 1e-9)
            if n_max / rate > _LONG_WALL_S:
                warnings.warn(_estimate_line(label, n_max, rate),
                              LongSimulationWarning, stacklevel=estimate)
        t_block = now
        if verbose and (s0 == 0 or s1 == n_max
                        or now - t_printed >= _PROGRESS_EVERY_S):
            t_printed = now
            print(f"[damadics] {label}: {s1}/{n_max} s simulated "
                  f"({100 * s1 / n_max:.0f} %), {now - t_start:.1f} s wall",
                  file=sys.stderr)
    return rec


def _measurements(rec, n, fault_specs, gens, noise, index, *, physical_units,
                  extended, tank):
    """Transducers (MODEL §3.7) applied to one lane's raw record."""
    r = rec[:n]
    f19 = np.clip(r[:, _act.R_F19], -1.0, 1.0)
    pre = {
        "CV": np.clip(r[:, _act.R_CV], 0.0, 1.0),
        "P1": np.clip(r[:, _act.R_P1] / 4e6, 0.0, 1.0),
        "P2": np.clip(r[:, _act.R_P2] / 4e6, 0.0, 1.0),
        "T1": np.clip(r[:, _act.R_T1] / 200.0, 0.0, 1.0),
        "X": np.clip(r[:, _act.R_XF], 0.0, 1.0),
        "F": np.clip(np.clip(r[:, _act.R_F] / 40.0, 0.0, 1.0) * (1.0 - f19), 0.0, 1.0),
    }
    if tank:
        pre["L"] = np.clip(r[:, _act.R_H] / 2.0, 0.0, 1.0)
    out = {}
    for name, v in pre.items():
        # DGen outputs the undisturbed CV; the tank loop's CV is the controller output
        if noise and name != "CV":
            sigma = noise.get(name, NOISE_STD) if isinstance(noise, dict) else NOISE_STD
            v = np.clip(v + gens[name].normal(0.0, sigma, n), 0.0, 1.0)
        if physical_units:
            v = v * SPANS[name]
        out[name] = pd.Series(v, index=index)
    if extended:
        f14 = np.clip(r[:, _act.R_F14], -1.0, 1.0)
        out["Pz"] = pd.Series(np.clip(r[:, _act.R_PZ] * 1e-6, 0.0, 1.0), index=index)
        out["CVI"] = pd.Series((r[:, _act.R_CVI] + 1.0) / 2.0, index=index)
        out["Ps"] = pd.Series(
            np.clip(np.clip(r[:, _act.R_PS] * 1e-6, 0.0, 1.0) * (1.0 - f14), 0.0, 1.0),
            index=index,
        )
    out.update(_fault_columns(fault_specs, n, index))
    df = pd.DataFrame(out)
    return df


def _time_index(n):
    return pd.RangeIndex(n, name="time_s")


# -----------------------------------------------------------------------------
# public: arbitrary inputs
# -----------------------------------------------------------------------------
def _input_array(inputs, physical_units):
    if isinstance(inputs, pd.DataFrame):
        missing = [c for c in INPUT_COLUMNS if c not in inputs.columns]
        if missing:
            raise ValueError(
                f"inputs lack column(s) {missing}; required: {list(INPUT_COLUMNS)}"
            )
        cols = [inputs[c].to_numpy(dtype=float, na_value=np.nan) for c in INPUT_COLUMNS]
        index = inputs.index.copy()
        if index.name is None:
            index = index.rename("time_s")
    elif isinstance(inputs, Mapping):
        missing = [c for c in INPUT_COLUMNS if c not in inputs]
        if missing:
            raise ValueError(
                f"inputs lack key(s) {missing}; required: {list(INPUT_COLUMNS)}"
            )
        cols = [np.asarray(inputs[c], dtype=float) for c in INPUT_COLUMNS]
        index = None
    else:
        raise ValueError(
            "inputs must be a pandas DataFrame or a mapping with 1-s signals "
            f"{list(INPUT_COLUMNS)}; got {type(inputs).__name__}"
        )
    for c, v in zip(INPUT_COLUMNS, cols, strict=True):
        if v.ndim != 1:
            raise ValueError(f"input {c} must be one-dimensional, got shape {v.shape}")
        if v.shape[0] != cols[0].shape[0]:
            raise ValueError("input signals must all have the same length")
        if not np.all(np.isfinite(v)):
            bad = int(np.flatnonzero(~np.isfinite(v))[0])
            raise ValueError(
                f"input {c} contains NaN or inf (first at sample {bad}); fill or "
                "cut gaps before simulating"
            )
    n = cols[0].shape[0]
    if n < 1:
        raise ValueError("inputs must contain at least one sample")
    u = np.vstack(cols)
    limits = ((1.0, "CV"), (4e6, "P1"), (4e6, "P2"), (200.0, "T1"))
    scale = np.array([1.0, 4e6, 4e6, 200.0])
    # the span is checked before scaling, so that absurd values cannot overflow
    for i, (hi, c) in enumerate(limits):
        lo_v, hi_v = u[i].min(), u[i].max()
        div = 1.0 if physical_units else scale[i]
        if lo_v < 0.0 or hi_v > hi / div * (1 + 1e-12):
            unit = {"CV": "0..1", "P1": "Pa", "P2": "Pa", "T1": "degC"}[c]
            span = f"[0, {hi:g}] {unit}" if physical_units else "[0, 1] (normalised)"
            raise ValueError(
                f"input {c} outside its transducer span {span}: "
                f"min {lo_v:g}, max {hi_v:g}. "
                + ("Pass physical_units=True for Pa / degC."
                   if not physical_units else "Use Pa for P1, P2 and degC for T1.")
            )
    if not physical_units:
        u = u * scale[:, None]
    if index is None:
        index = _time_index(n)
    return np.ascontiguousarray(u), index


def simulate(inputs, faults=None, *, noise=True, random_state=None,
             physical_units=False, interpolation="linear", extended=False,
             verbose=False):
    """Simulate the DAMADICS actuator on user-given 1-s input signals.

    This is DABLib's Example II use: feed recorded (or designed) controller
    output and process conditions, get the simulated measurements. The
    actuator is integrated with RK4 at 2.5 ms; between two 1-s samples the
    inputs are interpolated (see ``interpolation``).

    Parameters
    ----------
    inputs : pandas.DataFrame or mapping
        Columns/keys ``CV`` (positioner set point, 0..1, 1 = closed),
        ``P1``, ``P2`` (valve inlet/outlet pressure) and ``T1`` (medium
        temperature), one row per second. Normalised like the library's
        transducers (P / 4 MPa, T / 200 degC) unless ``physical_units``.
        Not modified.
    faults : None, Scenario or mapping, default=None
        ``None`` for a fault-free run; a :class:`Scenario` (its fault
        schedule); or a mapping ``fault id (1..19 or "f13") ->`` either a
        :class:`FaultSchedule` (FGen step/ramp, evaluated every 2.5 ms) or
        an array of signed fault values, one per 1-s sample and held for
        that second (custom schedules, any mode), or a scalar (constant).
        Values must lie in the fault's range (:data:`FAULTS`).
    noise : bool or dict, default=True
        Add the transducer noise (sigma :data:`NOISE_STD` per sensor,
        independent streams) to the measurements, and the noise of the CV
        transducer (plus its 50 Hz part) to the CV entering the actuator.
        A dict ``{measurement: sigma}`` sets the sensor-noise level of the
        named measurements (e.g. :data:`PLANT_NOISE`), the others keep
        :data:`NOISE_STD`.
    random_state : None, int, numpy Generator or SeedSequence, default=None
        Seed of all noise streams; the same seed gives identical data.
    physical_units : bool, default=False
        Inputs and outputs in Pa (P1, P2), degC (T1), m (X), t/h (F) instead
        of normalised units. Outputs are the normalised measurements times
        the transducer span, so clipping and noise are kept.
    interpolation : {"linear", "zoh"}, default="linear"
        How the 1-s inputs are held between samples.
    extended : bool, default=False
        Also return the ExtAct outputs ``Pz`` (supply pressure / 1 MPa),
        ``CVI`` (positioner controller output, (CVI+1)/2) and ``Ps``
        (chamber pressure / 1 MPa, with fault f14), noise-free as in DABLib.
    verbose : bool, default=False
        Print progress to stderr: after the first and the last 500 simulated
        seconds, and in between at most every 5 s of wall clock.

    Returns
    -------
    pandas.DataFrame
        One row per input sample (index of ``inputs`` if a DataFrame, else
        ``RangeIndex`` named ``"time_s"``): ``CV`` (the undisturbed set
        point, as DGen records it), ``P1, P2, T1`` (what the transducers
        measure, i.e. after faults f7/f17), ``X`` (rod displacement =
        valve closing, after f13), ``F`` (flow, after f19), all sampled at
        the exact second as DGen's 1-s zero-order hold; ``fault`` (id of
        the active fault, 0 if none; the lowest id when several are
        active), ``fault_strength`` (its signed value) and, when several
        faults are given, one column ``f<id>`` per fault.

    Raises
    ------
    ValueError
        Missing columns, NaN/inf or out-of-span inputs, unknown fault id,
        fault values outside their range.

    Warns
    -----
    LongSimulationWarning
        (in ``gmdh_sklearn.damadics._scenarios``) For runs beyond an hour of
        simulated time (3600 samples) whose wall clock, estimated from the
        speed of the second 500-s block, exceeds a minute: one line with the
        estimate (a day of actuator time takes tens of seconds, ``10**7`` s
        most of an hour).

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from gmdh_sklearn.damadics import simulate, FaultSchedule
    >>> n = 120
    >>> u = pd.DataFrame({"CV": np.full(n, 0.6), "P1": 0.875, "P2": 0.65,
    ...                   "T1": 0.215})
    >>> df = simulate(u, {18: FaultSchedule(0.5, t_from=60)}, random_state=0)
    >>> list(df.columns)
    ['CV', 'P1', 'P2', 'T1', 'X', 'F', 'fault', 'fault_strength']
    >>> bool(df["F"].iloc[100] > df["F"].iloc[50])
    True
    """
    if interpolation not in ("linear", "zoh"):
        raise ValueError(
            f"interpolation must be 'linear' or 'zoh', got {interpolation!r}"
        )
    noise = _check_noise(noise)
    u, index = _input_array(inputs, physical_units)
    n = u.shape[1]
    specs = _parse_faults(faults, n)
    gens = _noise_generators(_seed_sequence(random_state))
    mode = _act.IN_LINEAR if interpolation == "linear" else _act.IN_ZOH
    rec = _run_kernel(mode, u, DGEN_SINES, [specs], [n], [gens["CV"]],
                      np.zeros(1, dtype=np.int64), noise, verbose=verbose,
                      estimate=3)
    return _measurements(rec[0], n, specs, gens, noise, index,
                         physical_units=physical_units, extended=extended,
                         tank=False)


# -----------------------------------------------------------------------------
# DGen and Step I
# -----------------------------------------------------------------------------
def dgen_inputs(duration_s, *, physical_units=False):
    """The DGen input signals (MODEL §5.1) sampled at 1 s.

    CV = 0.5 + 0.25 sin(2 pi 0.01 t); P1 = 3.5 MPa + 175 kPa sin(2 pi 0.1 t);
    P2 = 2.6 MPa + 26 kPa sin(2 t); T1 = 43 degC.

    Note that the scenario runners (:func:`run_scenario`,
    :func:`fault_free_record` with ``excitation="dgen"``) feed these sines to
    the actuator in continuous time, as DGen does; passing this 1-s table to
    :func:`simulate` interpolates it instead (P2's period is pi seconds, so
    the 1-s samples alias it).

    Parameters
    ----------
    duration_s : int
        Number of 1-s samples (t = 0 .. duration_s - 1).
    physical_units : bool, default=False
        Pa and degC instead of normalised P/4 MPa, T/200 degC.

    Returns
    -------
    pandas.DataFrame
        Columns ``CV, P1, P2, T1``, index ``time_s``.

    Examples
    --------
    >>> from gmdh_sklearn.damadics import dgen_inputs
    >>> dgen_inputs(3).round(4).to_dict("list")["CV"]
    [0.5, 0.5157, 0.5313]
    """
    n = _check_duration(duration_s)
    t = np.arange(n, dtype=float)
    vals = DGEN_SINES[:, :1] + DGEN_SINES[:, 1:2] * np.sin(
        DGEN_SINES[:, 2:3] * t + DGEN_SINES[:, 3:4]
    )
    scale = [1.0, 4e6, 4e6, 200.0]
    return pd.DataFrame(
        {c: vals[i] / (1.0 if physical_units else scale[i])
         for i, c in enumerate(INPUT_COLUMNS)},
        index=_time_index(n),
    )


@dataclass(frozen=True)
class Scenario:
    """One DGen scenario: a fault, its mode and the benchmark time zones.

    Defaults follow DGen and PICalc (MODEL §5.2-§5.3); only ``fault`` and
    ``mode`` are required. Construct Step-I scenarios with
    :func:`step1_scenarios`.

    Parameters
    ----------
    fault : int or str
        Fault id 1..19 (or ``"f13"``).
    mode : {"small", "medium", "big", "incipient"}
        Must be a mode DGen defines for the fault (:attr:`FaultInfo.modes`).
    fs_max : float, optional
        Maximum strength; default 0.25 / 0.5 / 0.75 / 1 for the modes.
    direction : {1, -1}, optional
        Fault direction; default the one DGen uses.
    t_on : float, default=300.0
        End of the set-up zone (s).
    t_from : float, default=900.0
        Fault start (s).
    t_fd : float, optional
        Ramp duration 0 -> 1 (s); default 0 (abrupt) or the fault's DGen
        incipient ramp (900 / 3600 / 86 400 s).
    t_hor : float, optional
        Benchmark horizon (s); default 1500 / 2400 / 5100 / 85 500 s as
        PICalc, or ``t_from + t_fd + 600`` when ``t_fd`` is given.
    duration : int, optional
        Simulated samples (t = 0 .. duration-1); default ``ceil(t_hor)``.

    Examples
    --------
    >>> from gmdh_sklearn.damadics import Scenario
    >>> s = Scenario(2, "incipient")
    >>> s.t_fd, s.t_hor, s.name
    (86400.0, 85500.0, 'f2I')
    >>> c = s.compressed(t_fd=3600)  # time-compressed for quick benchmarks
    >>> c.t_fd, c.t_hor, c.duration
    (3600.0, 5100.0, 5100)
    """

    fault: int
    mode: str
    fs_max: float | None = None
    direction: int | None = None
    t_on: float = 300.0
    t_from: float = 900.0
    t_fd: float | None = None
    t_hor: float | None = None
    duration: int | None = None

    def __post_init__(self):
        fid = _fault_id(self.fault)
        info = FAULTS[fid]
        info.check_mode(self.mode)
        set_ = object.__setattr__
        for name in ("t_on", "t_from", "t_fd", "t_hor"):
            value = getattr(self, name)
            optional = name in ("t_fd", "t_hor")
            if (value is None and optional) or (
                isinstance(value, (Real, np.number)) and not isinstance(value, bool)
            ):
                continue
            raise TypeError(
                f"Scenario.{name} must be a number of seconds"
                + (" or None (the default)" if optional else "")
                + f", got {value!r}"
            )
        set_(self, "fault", fid)
        if self.fs_max is None:
            set_(self, "fs_max", MODES[self.mode])
        if self.direction is None:
            set_(self, "direction", info.direction)
        if self.t_fd is None:
            set_(self, "t_fd", info.t_fd if self.mode == "incipient" else 0.0)
            if self.t_hor is None:
                set_(self, "t_hor", info.t_hor(self.mode))
        elif self.t_hor is None:
            set_(self, "t_hor", self.t_from + self.t_fd + 600.0)
        for name in ("t_on", "t_from", "t_fd", "t_hor"):
            value = float(getattr(self, name))
            if not math.isfinite(value):  # NaN fails every order check below
                raise ValueError(
                    f"Scenario.{name} must be a finite number of seconds, got "
                    f"{value}"
                )
            set_(self, name, value)
        if self.duration is None:
            set_(self, "duration", math.ceil(self.t_hor))
        set_(self, "duration", _check_duration(self.duration))
        if self.mode == "incipient" and self.t_fd <= 0:
            raise ValueError(f"an incipient scenario needs t_fd > 0, got {self.t_fd}")
        if self.mode != "incipient" and self.t_fd != 0:
            raise ValueError(f"an abrupt scenario ({self.mode}) needs t_fd = 0")
        if not 0.0 <= self.t_on <= self.t_from < self.t_hor:
            raise ValueError(
                "time zones must satisfy 0 <= t_on <= t_from < t_hor; got "
                f"t_on={self.t_on}, t_from={self.t_from}, t_hor={self.t_hor}"
            )
        if self.duration <= self.t_from:
            # the run would end before the fault starts: a fault-free record
            raise ValueError(
                f"Scenario duration={self.duration} s ends before the fault starts "
                f"(t_from={self.t_from} s), so the run would hold no fault; pass "
                f"duration > t_from, e.g. the default ceil(t_hor) = "
                f"{math.ceil(self.t_hor)}"
            )
        # validates fs_max, direction and range
        _parse_faults({fid: self.schedule}, 1)

    @property
    def info(self):
        """:class:`FaultInfo` of the scenario's fault."""
        return FAULTS[self.fault]

    @property
    def name(self):
        """Short name, e.g. ``"f1S"``, ``"f13I"``."""
        return f"f{self.fault}{self.mode[0].upper()}"

    @property
    def schedule(self):
        """The FGen :class:`FaultSchedule` of this scenario."""
        return FaultSchedule(float(self.fs_max), int(self.direction),
                             t_from=self.t_from, t_fd=self.t_fd)

    def compressed(self, t_fd):
        """The same scenario with a shorter ramp: ``t_hor = t_from + t_fd + 600``.

        Parameters
        ----------
        t_fd : float
            New ramp duration in seconds (incipient scenarios only).

        Returns
        -------
        Scenario
        """
        if self.mode != "incipient":
            raise ValueError(
                f"only incipient scenarios can be compressed, not {self.name}"
            )
        t_hor = self.t_from + float(t_fd) + 600.0
        return dataclasses.replace(self, t_fd=float(t_fd), t_hor=t_hor,
                                   duration=math.ceil(t_hor))


# Step-I list of MODEL §5.3 (fixed order, numbers 1..44)
_STEP1 = [
    (1, "small"), (1, "medium"), (1, "big"), (2, "big"),
    (7, "small"), (7, "medium"), (7, "big"),
    (8, "small"), (8, "medium"), (8, "big"),
    (10, "small"), (10, "medium"), (10, "big"), (11, "big"),
    (12, "small"), (12, "medium"), (12, "big"),
    (13, "small"), (13, "medium"), (13, "big"),
    (14, "small"), (14, "medium"), (14, "big"), (15, "big"),
    (16, "small"), (16, "medium"), (16, "big"), (17, "big"),
    (18, "small"), (18, "medium"), (18, "big"),
    (19, "small"), (19, "medium"), (19, "big"),
    (2, "incipient"), (3, "incipient"), (4, "incipient"), (5, "incipient"),
    (6, "incipient"), (9, "incipient"), (11, "incipient"), (13, "incipient"),
    (17, "incipient"), (18, "incipient"),
]


def step1_scenarios():
    """The 44 Step-I scenarios of the DAMADICS benchmark, in a fixed order.

    34 abrupt (small/medium/big as DGen allows) followed by 10 incipient
    scenarios, numbered as in MODEL.md §5.3.

    Returns
    -------
    list of Scenario

    Examples
    --------
    >>> from gmdh_sklearn.damadics import step1_scenarios
    >>> sc = step1_scenarios()
    >>> len(sc), sc[0].name, sc[-1].name
    (44, 'f1S', 'f18I')
    """
    return [Scenario(f, m) for f, m in _STEP1]


def _dgen_chunk(items, seeds, noise, verbose, estimate=0):
    """Run DGen lanes in one kernel call; one DataFrame per (specs, n, scenario)."""
    gens = [_noise_generators(s) for s in seeds]
    # lanes with the same seed share the CV-noise row (identical streams)
    keys, cv_gens, cv_row = {}, [], []
    for s, g in zip(seeds, gens, strict=True):
        key = (s.entropy, s.spawn_key)
        if key not in keys:
            keys[key] = len(cv_gens)
            cv_gens.append(g["CV"])
        cv_row.append(keys[key])
    specs = [it[0] for it in items]
    n = [it[1] for it in items]
    label = (items[0][2].name if items[0][2] is not None else "fault-free") \
        if len(items) == 1 else f"{len(items)} scenarios"
    rec = _run_kernel(_act.IN_SINES, np.zeros((4, 1)), DGEN_SINES, specs, n,
                      cv_gens, np.asarray(cv_row, dtype=np.int64), noise,
                      verbose=verbose, label=label, estimate=estimate)
    out = []
    for ln, (sp, nl, sc) in enumerate(items):
        df = _measurements(rec[ln], nl, sp, gens[ln], noise, _time_index(nl),
                           physical_units=False, extended=False, tank=False)
        if sc is not None:
            df.attrs["scenario"] = sc
        out.append(df)
    return out


def _scenario_item(sc):
    return ({sc.fault: sc.schedule}, sc.duration, sc)


def _check_scenario(sc):
    if not isinstance(sc, Scenario):
        raise ValueError(f"expected a Scenario, got {type(sc).__name__}")
    return sc


def run_scenario(scenario, *, noise=True, random_state=None, verbose=False):
    """Simulate one DGen scenario (DGen sine inputs, FGen fault schedule).

    Parameters
    ----------
    scenario : Scenario
    noise : bool or dict, default=True
        As in :func:`simulate`.
    random_state : None, int, numpy Generator or SeedSequence, default=None
        Noise seed. The noise streams do not depend on the fault, so a
        fault-free run (:func:`fault_free_record`) with the same seed has
        identical noise and the difference of the two is the fault effect.
    verbose : bool, default=False

    Returns
    -------
    pandas.DataFrame
        As :func:`simulate`, ``scenario.duration`` rows; the scenario is in
        ``df.attrs["scenario"]``.

    Examples
    --------
    >>> from gmdh_sklearn.damadics import Scenario, run_scenario
    >>> sc = Scenario(18, "small", duration=960)
    >>> df = run_scenario(sc, random_state=0)
    >>> int(df["fault"].iloc[950]), float(df["fault_strength"].iloc[950])
    (18, 0.25)
    """
    sc = _check_scenario(scenario)
    noise = _check_noise(noise)
    return _dgen_chunk([_scenario_item(sc)], [_seed_sequence(random_state)],
                       noise, verbose)[0]


def run_scenarios(scenarios, *, noise=True, n_jobs=None, random_state=None,
                  independent_noise=False, verbose=False):
    """Simulate many DGen scenarios, vectorised and in parallel.

    All DGen scenarios share the input signals, so each joblib task runs a
    group of scenarios as lanes of one compiled time loop; groups are
    balanced by simulated time.

    Parameters
    ----------
    scenarios : iterable of Scenario
    noise : bool or dict, default=True
        As in :func:`simulate`.
    n_jobs : int or None, default=None
        joblib workers (None = 1 unless inside a ``joblib.parallel_config``).
    random_state : None, int, numpy Generator or SeedSequence, default=None
        Noise seed.
    independent_noise : bool, default=False
        False: every scenario gets the same noise realisation (as DABLib,
        whose transducers have fixed seeds), so scenarios differ only by
        their faults. True: one independent stream set per scenario.
    verbose : bool, default=False

    Returns
    -------
    list of pandas.DataFrame
        One per scenario, in the given order (see :func:`run_scenario`).

    Examples
    --------
    >>> from gmdh_sklearn.damadics import Scenario, run_scenarios
    >>> sc = [Scenario(1, "big", duration=950), Scenario(19, "small", duration=950)]
    >>> [len(df) for df in run_scenarios(sc, random_state=0)]
    [950, 950]
    """
    scenarios = [_check_scenario(s) for s in scenarios]
    noise = _check_noise(noise)
    if not scenarios:
        return []
    root = _seed_sequence(random_state)
    if independent_noise:
        seeds = [_child(root, 1000 + i) for i in range(len(scenarios))]
    else:
        seeds = [root] * len(scenarios)
    n_workers = max(1, min(effective_n_jobs(n_jobs), len(scenarios)))
    # longest-processing-time-first partition of the lanes over the workers
    groups = _balanced([sc.duration for sc in scenarios], n_workers)
    results = Parallel(n_jobs=n_workers)(
        delayed(_dgen_chunk)([_scenario_item(scenarios[i]) for i in g],
                             [seeds[i] for i in g], noise, verbose)
        for g in groups
    )
    out = [None] * len(scenarios)
    for g, res in zip(groups, results, strict=True):
        for i, df in zip(g, res, strict=True):
            out[i] = df
    return out


# -----------------------------------------------------------------------------
# identification data and the tank loop
# -----------------------------------------------------------------------------
def _smooth_random(rng, n, knot_s, lo, hi):
    """Smooth random signal in [lo, hi]: monotone cubic through random knots."""
    from scipy.interpolate import PchipInterpolator

    n_knots = max(2, math.ceil(n / knot_s) + 1)
    tk = np.arange(n_knots) * knot_s
    yk = rng.uniform(lo, hi, n_knots)
    return PchipInterpolator(tk, yk)(np.arange(n, dtype=float))


def fault_free_record(duration_s, *, excitation="dgen", noise=True,
                      random_state=None, cv_range=(0.25, 0.9), hold_s=(10, 60),
                      verbose=False):
    """Fault-free actuator data for model identification.

    Parameters
    ----------
    duration_s : int
        Number of 1-s samples.
    excitation : {"dgen", "random"}, default="dgen"
        ``"dgen"``: the DGen sines (MODEL §5.1), identical to a Step-I
        scenario without fault. ``"random"``: richer, seeded excitation so a
        model is not identified on a single sine: CV in random steps (levels
        uniform in ``cv_range``, each held ``hold_s[0]..hold_s[1]`` s);
        P1 slowly varying in 3.3..3.7 MPa (knots every 60 s), P2 in
        2.55..2.65 MPa (knots every 20 s), T1 in 35..50 degC (knots every
        600 s), all smooth (monotone cubic between random knots).
    noise : bool or dict, default=True
        As in :func:`simulate`.
    random_state : None, int, numpy Generator or SeedSequence, default=None
        Seeds the noise and, for ``"random"``, the excitation.
    cv_range : tuple of float, default=(0.25, 0.9)
        CV levels of the random excitation (0..1). X below about 0.44 of
        the stroke saturates F' at 1, so lower levels carry little flow
        information.
    hold_s : tuple of int, default=(10, 60)
        Minimum and maximum hold time of a CV level, s.
    verbose : bool, default=False
        Progress on stderr, and the estimate for long runs, as
        :func:`simulate`.

    Returns
    -------
    pandas.DataFrame
        As :func:`simulate` (fault columns all zero).

    Examples
    --------
    >>> from gmdh_sklearn.damadics import fault_free_record
    >>> df = fault_free_record(200, excitation="random", random_state=0)
    >>> df.shape, int(df["fault"].abs().max())
    ((200, 8), 0)
    """
    n = _check_duration(duration_s)
    noise = _check_noise(noise)
    if excitation not in ("dgen", "random"):
        raise ValueError(f"excitation must be 'dgen' or 'random', got {excitation!r}")
    root = _seed_sequence(random_state)
    if excitation == "dgen":
        return _dgen_chunk([({}, n, None)], [root], noise, verbose, 4)[0]
    lo, hi = (float(v) for v in cv_range)
    if not 0.0 <= lo < hi <= 1.0:
        raise ValueError(
            f"cv_range must satisfy 0 <= low < high <= 1, got {cv_range!r}"
        )
    h_lo, h_hi = hold_s
    if not 1 <= h_lo <= h_hi:
        raise ValueError(f"hold_s must satisfy 1 <= min <= max, got {hold_s!r}")
    # the excitation uses its own child of the seed so that noise streams stay
    # those of a DGen run with the same seed
    rng = np.random.default_rng(_child(root, 100))
    cv = np.empty(n)
    i = 0
    while i < n:
        d = int(rng.integers(h_lo, h_hi + 1))
        cv[i:i + d] = rng.uniform(lo, hi)
        i += d
    u = {
        "CV": cv,
        "P1": _smooth_random(rng, n, 60, 3.3e6, 3.7e6),
        "P2": _smooth_random(rng, n, 20, 2.55e6, 2.65e6),
        "T1": _smooth_random(rng, n, 600, 35.0, 50.0),
    }
    return simulate(u, noise=noise, random_state=root, physical_units=True,
                    interpolation="zoh", verbose=verbose).pipe(_to_normalised)


def _balanced(sizes, n_workers):
    """Longest-processing-time-first partition of items over workers."""
    order = sorted(range(len(sizes)), key=lambda i: -sizes[i])
    groups = [[] for _ in range(max(1, n_workers))]
    load = [0] * len(groups)
    for i in order:
        w = int(np.argmin(load))
        groups[w].append(i)
        load[w] += sizes[i]
    return [g for g in groups if g]


def fault_free_records(duration_s, random_states, *, excitation="dgen", noise=True,
                       n_jobs=None):
    """Many fault-free records at once, vectorised and in parallel.

    The same records as ``[fault_free_record(duration_s, excitation=e,
    noise=noise, random_state=s) for s, e in ...]``, simulated together:
    DGen records run as lanes of one compiled time loop per joblib task
    (as :func:`run_scenarios`), random-excitation records one per task.

    Parameters
    ----------
    duration_s : int
        Samples (1 s) of every record.
    random_states : sequence
        One seed per record (see :func:`fault_free_record`).
    excitation : {"dgen", "random"} or sequence of them, default="dgen"
        One excitation for all records, or one per record.
    noise : bool or dict, default=True
        As in :func:`simulate`.
    n_jobs : int or None, default=None
        joblib workers.

    Returns
    -------
    list of pandas.DataFrame
        One per seed, in order.

    Examples
    --------
    >>> from gmdh_sklearn.damadics import fault_free_record, fault_free_records
    >>> a, b = fault_free_records(300, [1, 2], excitation=["dgen", "random"])
    >>> bool(a.equals(fault_free_record(300, random_state=1)))
    True
    """
    n = _check_duration(duration_s)
    noise = _check_noise(noise)
    seeds = list(random_states)
    kinds = [excitation] * len(seeds) if isinstance(excitation, str) else list(
        excitation)
    if len(kinds) != len(seeds):
        raise ValueError(
            f"excitation gives {len(kinds)} kinds for {len(seeds)} records; pass "
            "one excitation, or one per record."
        )
    for kind in kinds:
        if kind not in ("dgen", "random"):
            raise ValueError(f"excitation must be 'dgen' or 'random', got {kind!r}")
    dgen = [i for i, k in enumerate(kinds) if k == "dgen"]
    rand = [i for i, k in enumerate(kinds) if k == "random"]
    n_workers = max(1, min(effective_n_jobs(n_jobs), max(len(seeds), 1)))
    # one task per worker for the DGen lanes, one per random record
    lane_groups = _balanced([1] * len(dgen), min(n_workers, max(len(dgen), 1)))
    tasks = [
        delayed(_dgen_chunk)([({}, n, None)] * len(g),
                             [_seed_sequence(seeds[dgen[i]]) for i in g], noise, False)
        for g in lane_groups if dgen
    ] + [
        delayed(fault_free_record)(n, excitation="random", noise=noise,
                                   random_state=seeds[i])
        for i in rand
    ]
    results = Parallel(n_jobs=n_workers)(tasks) if tasks else []
    out = [None] * len(seeds)
    k = 0
    for g in lane_groups if dgen else []:
        for i, df in zip(g, results[k], strict=True):
            out[dgen[i]] = df
        k += 1
    for i, df in zip(rand, results[k:], strict=True):
        out[i] = df
    return out


def _to_normalised(df):
    for c in MEASURED_COLUMNS:
        df[c] = df[c] / SPANS[c]
    return df


def simulate_tank_loop(duration_s, faults=None, *, setpoint=0.5, h0=0.9, t1=43.0,
                       noise=True, random_state=None, physical_units=False,
                       extended=False, verbose=False):
    """The actuator in DABLib's closed-loop tank process (Example IV, MODEL §5.4).

    A pump (3.5 MPa) feeds a 20 m^2 tank through the valve: P1 = 3.5 MPa -
    1000 F, P2 = 2.2 MPa + 10 kPa (5 + h) + 100 F (F in t/h, h in m),
    outflow 0.0013 sqrt(2 g h) m^3/s. A proportional level controller,
    CV = sat01(100 lag_0.5s(h/2 - setpoint)) (reverse acting: the valve is
    fail-open), closes the loop, so faults are partly compensated by the
    controller (visible as a CV shift).

    Parameters
    ----------
    duration_s : int
        Number of 1-s samples.
    faults : None or mapping, default=None
        As in :func:`simulate`.
    setpoint : float, default=0.5
        Level set point, fraction of the 2-m tank height.
    h0 : float, default=0.9
        Initial level, m (0..2).
    t1 : float, default=43.0
        Water temperature, degC.
    noise, random_state, physical_units, extended, verbose
        As in :func:`simulate`. The level loop itself uses the noise-free
        level.

    Returns
    -------
    pandas.DataFrame
        Columns of :func:`simulate` (``CV`` is the level controller output)
        plus ``L``, the measured level h / 2 m.

    Examples
    --------
    >>> from gmdh_sklearn.damadics import simulate_tank_loop
    >>> df = simulate_tank_loop(300, random_state=0)
    >>> abs(float(df["L"].iloc[-50:].mean()) - 0.5) < 0.02
    True
    """
    n = _check_duration(duration_s)
    for name, v, lo, hi in (("setpoint", setpoint, 0.0, 1.0), ("h0", h0, 0.0, 2.0),
                            ("t1", t1, 0.0, 200.0)):
        if not (isinstance(v, (int, float, np.integer, np.floating))
                and lo <= v <= hi):
            raise ValueError(f"{name} must be a number in [{lo}, {hi}], got {v!r}")
    specs = _parse_faults(faults, n)
    gens = _noise_generators(_seed_sequence(random_state))
    u = np.array([[0.0], [0.0], [0.0], [float(t1)]])
    rec = _run_kernel(_act.IN_ZOH, u, DGEN_SINES, [specs], [n], [gens["CV"]],
                      np.zeros(1, dtype=np.int64), noise, process=1,
                      setpoint=float(setpoint), h0=float(h0), verbose=verbose,
                      label="tank loop", estimate=3)
    return _measurements(rec[0], n, specs, gens, noise, _time_index(n),
                         physical_units=physical_units, extended=extended,
                         tank=True)
