"""The DAMADICS actuator (DABLib v1.22 ``Act``): a numba-compiled kernel.

The model is DABLib's actuator block by block [1]_; the step structure is
Simulink's: fixed-step RK4 with h = 2.5 ms over the six continuous states
(rod position, rod velocity, air mass, absolute chamber pressure, two
set-point filter states). What Simulink computes in the output phase of a
major step and holds -- the ``Memory`` feedbacks (rod position X for the
spring, the lower end stop and f8; chamber pressure Ps for the air-flow and
leak laws, all the value of the previous major step), the histories of the
two backlash blocks and their direction decoders, the end-stop velocity
reset, the 35-ms zero-order hold of the positioner controller, the inputs and
the fault values -- is computed once per major step and held over the four
RK4 stages. The direct-feedthrough blocks between the position state and the
force (friction backlash with the held history, travel bound, valve force
Fvc, chamber volume, upper end-stop test) are re-evaluated at every stage,
as in Simulink's minor steps.

Private module: :func:`_advance` integrates a block of steps for several
*lanes* (independent actuators sharing the same input signals, e.g. the
Step-I scenarios, which all use the DGen sines) and records the raw physical
signals at every 1-s sample. Transducers and noise are applied by the caller.

{references_dablib_bartys2006}
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .._docs import fill_text

__doc__ = fill_text(__doc__)

# --- integration -------------------------------------------------------------
H = 0.0025  # fixed step of ode4, s (mandatory in DABLib)
STEPS_PER_S = 400  # 1-s samples of DGen
ZOH_STEPS = 14  # positioner controller sample time 0.035 s

# --- physical parameters (MODEL §3.8) ----------------------------------------
L = 0.0381  # stroke, m
AE = 0.029  # effective diaphragm area, m^2
V0 = 0.0055  # chamber dead volume, m^3
PATM = 101325.0  # Pa
R_AIR = 287.0
T0 = 293.0
M0 = PATM * V0 / (R_AIR * T0)  # initial air mass, kg
PZ = 600000.0  # supply pressure (gauge), Pa
PZ_CUT = 120000.0
K_AIR = 2.5e-6  # E/P-to-chamber flow coefficient, kg/s/sqrt(Pa)
K_LEAK = 2e-6 * 0.1  # leak coefficient of f9/f10
M_MAX = 0.1
P_MAX = 700000.0
MASS = 2.0  # moving mass, kg
G = 9.81
K_SPRING = 60892.0  # N/m
X0 = 0.009525  # initial spring compression, m
C_VISC = 1500.0  # N s/m
POS_MIN = -0.05 * L
POS_MAX = 1.25 * L
V_SAT = 0.02  # velocity limit towards the chamber, m/s
TAU_SP = 0.3  # set-point filter time constant, s
KP = 100.0  # positioner gain
KV = 120.0  # main valve Kv
KV_BYPASS = 19.75
A_PLUG = math.pi * 0.05**2 / 4.0  # plug area for the vena-contracta force

# --- tables (MODEL §3.2, §3.5, §3.6) -------------------------------------------
EP_X = np.array([-1.0, -0.94, -0.54, 0.46, 0.86, 1.0])
EP_Y = np.array([-0.55, -0.55, -0.02, 0.02, 1.0, 1.0])
RC_X = np.array([0.0, 1723763.0, 3447527.0, 6895055.0, 13790111.0,
                 17237639.0, 20685166.0])
RC_Y = np.array([0.94, 0.87, 0.84, 0.79, 0.75, 0.725, 0.685])
KM_X = np.array([0.0, 10, 20, 30, 40, 50, 60, 70, 80, 90, 99, 100])
KM_Y = np.array([1.0, 0.95, 0.90, 0.85, 0.785, 0.725, 0.67, 0.61, 0.555,
                 0.50, 0.45, 0.40])
KMB_X = np.arange(0.0, 101.0, 10.0)
KMB_Y = np.array([0.45, 0.50, 0.555, 0.61, 0.67, 0.725, 0.785, 0.85, 0.90,
                  0.95, 1.0])
CT_X = np.array([0.0, 10, 20, 50, 110])
CT_Y = np.array([5.26, 5.02, 4.81, 4.69, 4.42]) * 1e-10

# --- tank process of DABLib Example IV (MODEL §5.4) -----------------------------
TANK_P0 = 3.5e6
TANK_AREA = 20.0
TANK_OUT = 0.0013
TANK_TAU = 0.5
TANK_GAIN = 100.0
TANK_HMAX = 2.0

# --- lane state layout ----------------------------------------------------------
S_POS, S_V, S_M, S_P, S_F1, S_F2 = 0, 1, 2, 3, 4, 5
S_XMEM, S_PSMEM, S_POSPREV, S_YFR, S_DIRFR = 6, 7, 8, 9, 10
S_XHPREV, S_YLEV, S_DIRLEV, S_CVI, S_COND = 11, 12, 13, 14, 15
S_FMEM, S_H, S_LAG = 16, 17, 18
S_T1LAST, S_PVLAST = 19, 20  # cache of the vapour pressure (T1 rarely changes)
N_STATE = 21

# --- recorded raw signals per 1-s sample ---------------------------------------
R_CV, R_P1, R_P2, R_T1, R_XF, R_F, R_F19 = 0, 1, 2, 3, 4, 5, 6
R_PZ, R_CVI, R_PS, R_F14, R_H = 7, 8, 9, 10, 11
N_REC = 12

# --- input modes ------------------------------------------------------------------
IN_SINES, IN_LINEAR, IN_ZOH = 0, 1, 2


def initial_state(n_lanes, h0=0.9):
    """State array of ``n_lanes`` actuators at rest (MODEL §3.0)."""
    s = np.zeros((n_lanes, N_STATE))
    s[:, S_M] = M0
    s[:, S_P] = PATM
    s[:, S_COND] = 1.0  # X^- = 0 at t = 0: the lower end-stop test holds
    s[:, S_H] = h0
    s[:, S_T1LAST] = np.nan
    return s


@njit(cache=True, inline="always")
def _sat(u, lo, hi):
    return lo if u < lo else (hi if u > hi else u)


@njit(cache=True, inline="always")
def _s01(u):
    return 0.0 if u < 0.0 else (1.0 if u > 1.0 else u)


@njit(cache=True)
def _lut(x, xs, ys):
    """1-D table look-up, linear, clamped at the ends."""
    n = xs.shape[0]
    if x <= xs[0]:
        return ys[0]
    if x >= xs[n - 1]:
        return ys[n - 1]
    i = 1
    while xs[i] < x:
        i += 1
    w = (x - xs[i - 1]) / (xs[i] - xs[i - 1])
    return ys[i - 1] + w * (ys[i] - ys[i - 1])


@njit(cache=True, inline="always")
def _km_lut(xpct, km_x, km_y):
    """The Km table of ``_lut`` with the segment found by arithmetic.

    Same formula as ``_lut`` (bitwise equal results); the breakpoints are
    0, 10, ..., 90, 99, 100 %, and this look-up runs at every RK4 stage.
    """
    if xpct <= 0.0:
        return km_y[0]
    if xpct >= 100.0:
        return km_y[11]
    if xpct > 99.0:
        i = 11
    elif xpct > 90.0:
        i = 10
    else:
        q = xpct / 10.0
        i = int(q)
        if i < q:  # ceil: the first breakpoint >= xpct, as _lut finds it
            i += 1
        if i < 1:
            i = 1
    w = (xpct - km_x[i - 1]) / (km_x[i] - km_x[i - 1])
    return km_y[i - 1] + w * (km_y[i] - km_y[i - 1])


@njit(cache=True, inline="always")
def _vapour_pressure(t1f):
    return 10.0 ** (10.7167 - 2141.0 / (t1f + 273.15))


@njit(cache=True)
def _density(t1f, p1v, ct_x, ct_y):
    t = _sat(t1f, 0.0, 110.0)
    if t < 30.0:
        rho_t = 1000.0 - ((t - 4.0) ** 2 / 503570.0) * (t + 283.0) * 1000.0 / (
            t + 67.2
        )
    else:
        rho_t = 1000.0 - ((t - 4.0) ** 2 / 466700.0) * (t + 273.0) * 1000.0 * (
            350.0 - t
        ) / ((t + 67.0) * (365.0 - t))
    return rho_t / (1.0 - _lut(t, ct_x, ct_y) * p1v)


@njit(cache=True)
def _valve(x_rod, p1f, p2f, t1f, pv, f2, f3, f5, f6, want_flow, tabs):
    """Main control valve (MODEL §3.5): returns (Fvc [N], Fv [t/h])."""
    rc_x, rc_y, km_x, km_y, ct_x, ct_y = tabs
    x = x_rod / L
    xs = _s01(x + 0.2 * _s01(f2))
    xv = _s01(xs - 0.1 * _s01(f3))
    p1v = p1f if p1f > pv else pv
    km = _lut(100.0 * xv, km_x, km_y)
    dp = p1v - p2f
    fvc = dp / km * A_PLUG
    if not want_flow:
        return fvc, 0.0
    if xv <= 0.975:
        kvr = math.exp(-5.0 * xv)
    else:
        kvr = math.exp(-5.0 * 0.975) * (1.0 - (xv - 0.975) / 0.025)
    kvr = _s01(kvr * (1.0 - 0.2 * _s01(f2)))
    kvr = _s01(kvr * (1.0 + 0.1 * _s01(f3)))
    kvr = kvr + 0.1 * _s01(f6)  # additive in the code (MODEL §3.9)
    rc = _lut(p1v, rc_x, rc_y)
    dp_allow = km * (p1v - rc * pv)
    if dp_allow < 0.0:
        dp_allow = 0.0
    dp_eff = dp if dp_allow > dp else dp_allow
    rho = _density(t1f, p1v, ct_x, ct_y)
    qv = 100.0 * KV * kvr * math.sqrt(abs(dp_eff) * 1e-6 / rho)
    fv = qv * rho / 1000.0 * (1.0 - 0.05 * _s01(f5))
    return fvc, fv


@njit(cache=True)
def _bypass(p1f, p2f, pv, f18, rc_x, rc_y, kmb_x, kmb_y):
    """Bypass valve V3 (MODEL §3.6): flow in t/h (= m^3/h at 1000 kg/m^3)."""
    xb = 1.0 - _s01(f18)
    kvb = KV_BYPASS * (1.0 - xb)
    if kvb == 0.0:
        return 0.0
    kmb = _lut(100.0 * xb, kmb_x, kmb_y)
    rc = _lut(p1f, rc_x, rc_y)
    dp = p1f - p2f
    dp_allow = kmb * (p1f - rc * pv)
    if dp_allow < 0.0:
        dp_allow = 0.0
    dp_eff = dp if dp_allow > dp else dp_allow
    return 100.0 * kvb * math.sqrt(abs(dp_eff) * 1e-6 / 1000.0)


@njit(cache=True, inline="always")
def _backlash(pos, pos_prev, dir_prev, yprev, width):
    """WUT backlash block: output and direction of the last non-zero increment.

    The output follows ``pos`` at half the dead band behind it, in the
    direction of the last non-zero increment, and holds ``yprev`` inside
    the band.
    """
    inc = pos - pos_prev
    d = dir_prev
    if inc > 0.0:
        d = 1.0
    elif inc < 0.0:
        d = -1.0
    if d > 0.0:
        y = pos - 0.5 * width
        if y < yprev:
            y = yprev
    else:
        y = pos + 0.5 * width
        if y > yprev:
            y = yprev
    return y, d


@njit(cache=True, inline="always")
def _deriv(pos, v, m, p, s1, s2, f_spring, ae_f, mdot, lo_stop, cvs, pos_prev,
           dir_mem, yprev, dbf, hbf, dp_valve, shift2, shift3, km_x, km_y):
    """Right-hand side of the six continuous states at one RK4 stage.

    Memory outputs (X^- in ``f_spring`` and ``lo_stop``, Ps^- in ``mdot``,
    the backlash and direction histories) and sampled signals (positioner
    output, inputs) are held; the direct-feedthrough blocks between the
    position state and the force -- friction backlash, travel bound, valve
    force, chamber volume -- are re-evaluated at the stage, as Simulink does
    in its minor steps.
    """
    y, _ = _backlash(pos, pos_prev, dir_mem, yprev, dbf)
    ypos = y if y > 0.0 else 0.0
    x_rod = hbf if hbf <= ypos else ypos
    up_stop = hbf <= x_rod
    xv = _s01(_s01(x_rod / L + shift2) - shift3)
    fvc = dp_valve / _km_lut(100.0 * xv, km_x, km_y) * A_PLUG
    vol = V0 + ae_f * x_rod
    fd = f_spring - fvc + ae_f * (p - PATM) - C_VISC * v
    dv = 0.0 if (lo_stop and fd <= 0.0) or (up_stop and fd > 0.0) else fd / MASS
    dpos = 0.0 if (pos >= POS_MAX and v > 0.0) or (pos <= POS_MIN and v < 0.0) else v
    dm = mdot
    if (m >= M_MAX and dm > 0.0) or (m <= 0.0 and dm < 0.0):
        dm = 0.0
    vs = _sat(v, -V_SAT, V_SAT)
    dp = p * (dm / m - ae_f * vs / vol) if m > 1e-12 else -p * ae_f * vs / vol
    if (p >= P_MAX and dp > 0.0) or (p <= 0.0 and dp < 0.0):
        dp = 0.0
    ds1 = (cvs - s1) / TAU_SP
    ds2 = (_sat(s1, -128.0, 127.0) - s2) / TAU_SP
    return dpos, dv, dm, dp, ds1, ds2


@njit(cache=True, inline="always")
def _fault_value(fpar, ln, fi, t, farr, k_sample):
    """Signed value of one fault at time t from its kernel parameter row."""
    mode = fpar[ln, fi, 0]
    if mode == 1.0:
        if t < fpar[ln, fi, 2] or t >= fpar[ln, fi, 3]:
            return 0.0
        rate = fpar[ln, fi, 5]
        if math.isinf(rate):
            mag = fpar[ln, fi, 4]
        else:
            mag = rate * (t - fpar[ln, fi, 2])
            if mag > fpar[ln, fi, 4]:
                mag = fpar[ln, fi, 4]
        return fpar[ln, fi, 1] * mag
    if mode == 2.0:
        row = int(fpar[ln, fi, 1])
        n = farr.shape[1]
        return farr[row, k_sample if k_sample < n else n - 1]
    return 0.0


@njit(cache=True)
def _block_inputs(k0, k1, in_mode, u_in, sines):
    """Shared inputs CV, P1, P2, T1 at every major step of the block."""
    u = np.empty((4, k1 - k0))
    n_in = u_in.shape[1]
    for k in range(k0, k1):
        j = k - k0
        if in_mode == IN_SINES:
            t = k / STEPS_PER_S
            for i in range(4):
                u[i, j] = sines[i, 0] + sines[i, 1] * math.sin(
                    sines[i, 2] * t + sines[i, 3])
        else:
            ks = k // STEPS_PER_S
            i0 = ks if ks < n_in else n_in - 1
            if in_mode == IN_LINEAR and i0 + 1 < n_in:
                w = (k % STEPS_PER_S) / STEPS_PER_S
                for i in range(4):
                    u[i, j] = u_in[i, i0] + w * (u_in[i, i0 + 1] - u_in[i, i0])
            else:
                for i in range(4):
                    u[i, j] = u_in[i, i0]
    return u


@njit(cache=True, nogil=True)
def _advance(state, k0, k1, in_mode, u_in, sines, fpar, fidx, nfault, farr,
             cv_noise, cv_row, n_samples, process, tank, rec, tables):
    """Integrate lanes from major step ``k0`` to ``k1`` (exclusive).

    Parameters
    ----------
    state : (n_lanes, N_STATE) float array, updated in place.
    k0, k1 : int, major-step range; step k is at time k*H.
    in_mode : IN_SINES (``sines`` rows offset, amplitude, omega, phase for CV,
        P1 [Pa], P2 [Pa], T1 [degC]), IN_LINEAR or IN_ZOH (``u_in`` is a
        (4, n) array of 1-s samples, interpolated between samples).
    fpar : (n_lanes, 20, 6) fault parameter rows (see ``_fault_value``);
        fidx/nfault list the active faults of each lane.
    farr : (n_rows, n) signed fault values per 1-s sample (mode 2 rows).
    cv_noise : (n_rows, k1-k0) noise added to CV at each step; cv_row maps
        lanes to rows.
    n_samples : (n_lanes,) number of 1-s samples wanted per lane.
    process : 0 = open loop (inputs drive the valve), 1 = tank loop (§5.4).
    tank : (2,) [level set point (0..1), unused].
    rec : (n_lanes, n_total_samples, N_REC) raw recorded signals.

    The shared inputs are computed once per block; each lane then runs its
    own time loop with the state held in local variables.
    """
    rc_x, rc_y, km_x, km_y, ct_x, ct_y, ep_x, ep_y, kmb_x, kmb_y = tables
    vtabs = (rc_x, rc_y, km_x, km_y, ct_x, ct_y)
    n_lanes = state.shape[0]
    u = _block_inputs(k0, k1, in_mode, u_in, sines)
    fv = np.zeros(20)
    hh = 0.5 * H
    h6 = H / 6.0
    for ln in range(n_lanes):
        k_end = min(k1, n_samples[ln] * STEPS_PER_S)
        if k_end <= k0:
            continue
        # lane state -> locals
        pos = state[ln, S_POS]
        v = state[ln, S_V]
        m = state[ln, S_M]
        pa = state[ln, S_P]
        s1 = state[ln, S_F1]
        s2 = state[ln, S_F2]
        x_mem = state[ln, S_XMEM]
        ps_mem = state[ln, S_PSMEM]
        pos_prev = state[ln, S_POSPREV]
        yprev = state[ln, S_YFR]
        dirf = state[ln, S_DIRFR]
        xh_prev = state[ln, S_XHPREV]
        ylp = state[ln, S_YLEV]
        dirl = state[ln, S_DIRLEV]
        cvi = state[ln, S_CVI]
        cond_prev = state[ln, S_COND]
        f_prev = state[ln, S_FMEM]
        h_t = state[ln, S_H]
        lag = state[ln, S_LAG]
        t1_last = state[ln, S_T1LAST]
        pvap = state[ln, S_PVLAST]
        row = cv_row[ln]
        nf = nfault[ln]
        for j in range(20):
            fv[j] = 0.0
        for k in range(k0, k_end):
            t = k / STEPS_PER_S  # exact at the 1-s samples (fault start times)
            ks = k // STEPS_PER_S
            at_sample = (k % STEPS_PER_S) == 0
            # --- faults (FGen, evaluated at every step)
            for j in range(nf):
                fi = fidx[ln, j]
                fv[fi] = _fault_value(fpar, ln, fi, t, farr, ks)
            # --- process: open loop or tank loop of Example IV
            t1 = u[3, k - k0]
            if process == 1:
                cv = _s01(TANK_GAIN * lag)
                p1 = TANK_P0 - 1000.0 * f_prev
                p2 = 2.2e6 + 10000.0 * (5.0 + h_t) + 100.0 * f_prev
            else:
                cv = u[0, k - k0]
                p1 = u[1, k - k0]
                p2 = u[2, k - k0]
            # --- external faults at the actuator boundary (§3.1)
            g17 = _sat(fv[17], -1.0, 1.0)
            p1f = p1
            p2f = p2
            if g17 > 0.0:
                p2f = p2 * (1.0 - abs(g17))
            else:
                p1f = p1 * (1.0 - abs(g17))
            p1f = _sat(p1f, 0.0, 4e6)
            p2f = _sat(p2f, 0.0, 4e6)
            t1f = _sat(t1, 0.0, 200.0) + 100.0 * _s01(fv[7])
            if fv[7] > 0.0:
                t1f += 200.0
            t1f = _sat(t1f, 0.0, 300.0)
            pzf = PZ * (1.0 - _s01(fv[16]))
            pzs = pzf if pzf >= PZ_CUT else 0.0
            # --- travel bound chain f2 -> f1 -> f3 (§3.4)
            hb = _sat(L * (1.0 - 0.2 * _sat(fv[2], -1.0, 1.0)), 0.0, L)
            hb = _sat(hb * (1.0 - _s01(fv[1])), 0.0, L)
            hbf = _sat(hb, 0.0, L) * (1.0 + 0.1 * _sat(fv[3], -1.0, 1.0))
            if hbf < 0.0:
                hbf = 0.0
            # --- packing friction backlash on pos (f4, f8), memory X^-
            db = _sat(L * (0.01 + _sat(fv[4], -1.0, 1.0)), 0.0, L)
            dbf = _sat(db * (1.0 + 0.5 * _s01(fv[8]) * (1.0 - x_mem / L)), 0.0, L)
            dir_mem = dirf
            y, dirf = _backlash(pos, pos_prev, dir_mem, yprev, dbf)
            ypos = y if y > 0.0 else 0.0
            x_rod = hbf if hbf <= ypos else ypos
            # --- end stops: reset the velocity integrator on every change
            lo_stop = x_mem <= 0.0
            cond = 1.0 if (lo_stop or hbf <= x_rod) else 0.0
            if cond != cond_prev:
                v = 0.0
            # --- positioner (§3.2): set point, rod sensor (f13), lever (f15)
            cv_noisy = _s01(_s01(cv) + cv_noise[row, k - k0])
            cvs = _sat(cv_noisy, 0.0, 1.024)
            xs = _sat(x_rod, -0.25 * L, 1.25 * L)
            xf = xs * (1.0 + 1.25 * _sat(fv[13], -1.0, 1.0))
            xfb = _sat(xf, -0.25 * L, 1.25 * L)
            xh = _sat(xfb, -0.01, 0.05)
            ds = L * _s01(fv[15])
            ylev, dirl = _backlash(xh, xh_prev, dirl, ylp, ds)
            if (k % ZOH_STEPS) == 0:
                ang = math.asin((ylev - 0.5 * L) / L) * (180.0 / math.pi)
                pv_pos = _sat(0.5 + ang / 60.0, -2.0, 2.0)
                sp = _sat(s2, -128.0, 127.0)
                cvi = _sat(_sat(KP * (sp - pv_pos), -128.0, 127.0), -1.0, 1.0)
            ep = _lut(_sat(cvi, -1.0, 1.0), ep_x, ep_y)
            cvp = _sat(_sat(ep * (1.0 - _sat(fv[12], -1.0, 1.0)), -1.0, 1.0),
                       -1.0, 1.0)
            # --- pneumatic chamber mass flows with memory Ps^- (§3.3)
            p_up = pzs if cvp > 0.0 else 0.0
            dpa = p_up - ps_mem
            mdot = K_AIR * abs(cvp) * math.sqrt(abs(dpa))
            if dpa < 0.0:
                mdot = -mdot
            elif dpa == 0.0:
                mdot = 0.0
            mdot -= K_LEAK * (_s01(fv[9]) + _s01(fv[10])) * math.sqrt(abs(ps_mem))
            ae_f = AE * (1.0 - _s01(fv[10]))
            # --- valve force (and flow when needed)
            if t1f != t1_last:
                pvap = _vapour_pressure(t1f)
                t1_last = t1f
            want_flow = at_sample or process == 1
            ps_now = pa - PATM
            if want_flow:
                _, fvalve = _valve(x_rod, p1f, p2f, t1f, pvap, fv[2], fv[3],
                                   fv[5], fv[6], True, vtabs)
                f_total = fvalve + _bypass(p1f, p2f, pvap, fv[18], rc_x, rc_y,
                                           kmb_x, kmb_y)
            else:
                f_total = 0.0
            # --- record the 1-s sample (DGen ZOH takes the value at t = k s)
            if at_sample:
                rec[ln, ks, R_CV] = cv
                rec[ln, ks, R_P1] = p1f
                rec[ln, ks, R_P2] = p2f
                rec[ln, ks, R_T1] = t1f
                rec[ln, ks, R_XF] = _sat(xf, 0.0, L) / L
                rec[ln, ks, R_F] = f_total
                rec[ln, ks, R_F19] = fv[19]
                rec[ln, ks, R_PZ] = pzf
                rec[ln, ks, R_CVI] = cvi
                rec[ln, ks, R_PS] = ps_now
                rec[ln, ks, R_F14] = fv[14]
                rec[ln, ks, R_H] = h_t
            # --- RK4 over the continuous states; the valve force and the
            # chamber volume follow the rod position within the step
            f_spring = MASS * G - K_SPRING * (x_mem + X0) * (1.0 - _s01(fv[11]))
            p1v = p1f if p1f > pvap else pvap
            dp_valve = p1v - p2f
            sh2 = 0.2 * _s01(fv[2])
            sh3 = 0.1 * _s01(fv[3])
            k1p, k1v, k1m, k1a, k1s, k1t = _deriv(
                pos, v, m, pa, s1, s2, f_spring, ae_f, mdot, lo_stop, cvs,
                pos_prev, dir_mem, yprev, dbf, hbf, dp_valve, sh2, sh3, km_x,
                km_y)
            k2p, k2v, k2m, k2a, k2s, k2t = _deriv(
                pos + hh * k1p, v + hh * k1v, m + hh * k1m, pa + hh * k1a,
                s1 + hh * k1s, s2 + hh * k1t, f_spring, ae_f, mdot, lo_stop,
                cvs, pos_prev, dir_mem, yprev, dbf, hbf, dp_valve, sh2, sh3,
                km_x, km_y)
            k3p, k3v, k3m, k3a, k3s, k3t = _deriv(
                pos + hh * k2p, v + hh * k2v, m + hh * k2m, pa + hh * k2a,
                s1 + hh * k2s, s2 + hh * k2t, f_spring, ae_f, mdot, lo_stop,
                cvs, pos_prev, dir_mem, yprev, dbf, hbf, dp_valve, sh2, sh3,
                km_x, km_y)
            k4p, k4v, k4m, k4a, k4s, k4t = _deriv(
                pos + H * k3p, v + H * k3v, m + H * k3m, pa + H * k3a,
                s1 + H * k3s, s2 + H * k3t, f_spring, ae_f, mdot, lo_stop,
                cvs, pos_prev, dir_mem, yprev, dbf, hbf, dp_valve, sh2, sh3,
                km_x, km_y)
            # --- memory updates (values of this major step)
            x_mem = x_rod
            ps_mem = ps_now
            pos_prev = pos
            yprev = y
            xh_prev = xh
            ylp = ylev
            cond_prev = cond
            pos = _sat(pos + h6 * (k1p + 2.0 * k2p + 2.0 * k3p + k4p),
                       POS_MIN, POS_MAX)
            v = v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
            m = _sat(m + h6 * (k1m + 2.0 * k2m + 2.0 * k3m + k4m), 0.0, M_MAX)
            pa = _sat(pa + h6 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a), 0.0, P_MAX)
            s1 = s1 + h6 * (k1s + 2.0 * k2s + 2.0 * k3s + k4s)
            s2 = s2 + h6 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t)
            if process == 1:
                # level loop states: slow, explicit Euler at the major step
                f_prev = f_total
                q_out = TANK_OUT * math.sqrt(2.0 * G * (h_t if h_t > 0.0 else 0.0))
                h_new = h_t + H * (f_total / 3600.0 - q_out) / TANK_AREA
                e = 0.5 * h_t - tank[0]
                lag += H * (e - lag) / TANK_TAU
                h_t = _sat(h_new, 0.0, TANK_HMAX)
        # locals -> lane state
        state[ln, S_POS] = pos
        state[ln, S_V] = v
        state[ln, S_M] = m
        state[ln, S_P] = pa
        state[ln, S_F1] = s1
        state[ln, S_F2] = s2
        state[ln, S_XMEM] = x_mem
        state[ln, S_PSMEM] = ps_mem
        state[ln, S_POSPREV] = pos_prev
        state[ln, S_YFR] = yprev
        state[ln, S_DIRFR] = dirf
        state[ln, S_XHPREV] = xh_prev
        state[ln, S_YLEV] = ylp
        state[ln, S_DIRLEV] = dirl
        state[ln, S_CVI] = cvi
        state[ln, S_COND] = cond_prev
        state[ln, S_FMEM] = f_prev
        state[ln, S_H] = h_t
        state[ln, S_LAG] = lag
        state[ln, S_T1LAST] = t1_last
        state[ln, S_PVLAST] = pvap


TABLES = (RC_X, RC_Y, KM_X, KM_Y, CT_X, CT_Y, EP_X, EP_Y, KMB_X, KMB_Y)
