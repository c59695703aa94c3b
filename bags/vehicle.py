"""Longitudinal vehicle + automatic-transmission model that turns a speed trace into transmission inputs.

Used only to *synthesise* plausible inputs for the gearloss node (input-shaft speed and torque, selected
gear with shift flag, oil temperature). It is not the loss model: the driveline efficiency used here to
convert wheel torque into input torque is a fixed, documented assumption, independent of whatever the
gearloss core predicts.

Sources of the equations (see bags/README.md for the full list and the parameter table):

* Road load / longitudinal force balance
  F_t = m g f_r cos(theta) + 1/2 rho c_d A v^2 + m g sin(theta) + m_eff dv/dt
  -- Guzzella & Sciarretta, "Vehicle Propulsion Systems", 3rd ed. (Springer 2013), Sec. 2.1
  (aerodynamic, rolling, uphill-driving and inertial forces); Gillespie, "Fundamentals of Vehicle
  Dynamics" (SAE 1992), Ch. 2 (acceleration performance) and Ch. 4 (road loads).
* Equivalent mass of rotating parts m_eff = m + J_wheels/r_w^2 + J_in (i_g i_fd / r_w)^2
  -- Gillespie (1992) Ch. 2 ("rotational inertia" / mass factor); Guzzella & Sciarretta (2013) Sec. 2.1.
* Kinematics of a geared driveline: omega_in = v i_fd |i_g| / r_w; T_in = F_t r_w / (i_fd |i_g| eta)
  (driving) or F_t r_w eta / (i_fd |i_g|) (overrun) -- Guzzella & Sciarretta (2013) Sec. 3.1 (gear-box
  models with constant efficiency).
* Engine drag at fuel cut-off: friction mean effective pressure of SI engines,
  tfmep[bar] = 0.97 + 0.15 (N/1000) + 0.05 (N/1000)^2 -- Heywood, "Internal Combustion Engine
  Fundamentals" (McGraw-Hill 1988), Ch. 13 (engine friction); torque = -(tfmep + p_pump) V_d / (4 pi)
  for a four-stroke engine (Heywood Ch. 2, definition of mean effective pressure).
* ATF viscosity-temperature: Walther / ASTM D341 through the paper's two points (30.6 cSt at 40 degC,
  8.0 cSt at 90 degC), as gearloss_core.gearbox.lubricant does.
* Oil temperature: lumped-capacitance (first-order) energy balance C dT/dt = sum(Q_in) - sum(Q_out)
  (e.g. Incropera & DeWitt, "Fundamentals of Heat and Mass Transfer", Sec. 5.1, lumped capacitance).

Everything that is an assumption is a named, documented field of one of the dataclasses below.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

#: Ratios of the bundled 8-speed (gearloss_core/data/zf8hp70.toml; the published 8HP70 ratios),
#: 4 decimals. Gear -1 = reverse.
TABLE_RATIOS: dict[int, float] = {
    1: 4.6957, 2: 3.1304, 3: 2.1039, 4: 1.6667, 5: 1.2845, 6: 1.0, 7: 0.8392, 8: 0.6667, -1: -3.2968,
}

RPM = 60.0 / (2.0 * math.pi)  # rad/s -> rpm


def gear_ratios() -> tuple[dict[int, float], str]:
    """Ratios input/output per gear and where they came from.

    Uses ``gearloss_core.evaluation.powerflow.GearTrain(load_transmission(), gear).ratio`` when it is importable and
    agrees with the published table; the values are rounded to the table's 4 decimals, so the generated
    bags are identical whichever source was used.
    """
    try:
        from gearloss_core.evaluation.powerflow import GearTrain
        from gearloss_core.gearbox.transmission import load_transmission

        t = load_transmission()
        core = {g: round(float(GearTrain(t, g).ratio), 4) for g in TABLE_RATIOS}
    except Exception as exc:  # core not available / not importable: fall back to the table
        return dict(TABLE_RATIOS), f"table (published 8HP70 ratios); gearloss_core unavailable: {type(exc).__name__}"
    if core != TABLE_RATIOS:
        raise RuntimeError(f"gearloss_core ratios {core} disagree with the published table {TABLE_RATIOS}")
    return core, "gearloss_core.evaluation.powerflow.GearTrain(load_transmission(), gear).ratio, rounded to 4 decimals"


@dataclass(frozen=True)
class VehicleParams:
    """Mid-size rear-wheel-drive sedan with an 8HP-class 8-speed automatic (all assumptions)."""

    mass: float = 1800.0            #: kg, vehicle test mass incl. driver and fuel
    g: float = 9.81                 #: m/s^2
    f_r: float = 0.011              #: -, rolling-resistance coefficient (radial tyres on asphalt)
    rho_air: float = 1.20           #: kg/m^3, air density at ~20 degC
    c_d: float = 0.27               #: -, drag coefficient
    frontal_area: float = 2.35      #: m^2  (c_d A = 0.63 m^2)
    wheel_radius: float = 0.33      #: m, dynamic rolling radius (e.g. 245/45 R18)
    final_drive: float = 3.15       #: -, axle ratio
    j_wheels: float = 4.4           #: kg m^2, four wheels + brake discs + half shafts
    j_input: float = 0.06           #: kg m^2, turbine + gear-set inertia reflected to the input shaft
    eta_driveline: float = 0.92     #: -, gearbox x axle efficiency used only to synthesise input torque
    p_max: float = 190e3            #: W, engine rated power (pedal estimate = demanded power / p_max)
    t_in_max: float = 700.0         #: N m, input-torque saturation (8HP70 class rating); also <= p_max/omega
    displacement: float = 2.0e-3    #: m^3, engine swept volume (for drag torque at fuel cut-off)
    p_pump_closed: float = 0.40e5   #: Pa, pumping mep at closed throttle added to friction mep
    idle_speed: float = 700.0 / RPM  #: rad/s, engine idle speed
    creep_torque: float = 50.0      #: N m, turbine torque at stall with the engine at idle (converter)
    overrun_open_max: float = 8.0   #: N m, max. drag through an open converter when the turbine overruns
    lockup_min_speed: float = 1050.0 / RPM  #: rad/s, converter opens below this input speed (or in 1st/N/R)
    lockup_hysteresis: float = 200.0 / RPM  #: rad/s, converter re-locks only above lockup_min_speed + this
    slip_coeff: float = 15.0        #: rad/s per sqrt(N m), open-converter slip speed ~ k sqrt(T_turbine)
    tc_stall_ratio: float = 2.0     #: -, converter torque ratio at stall (linear to 1.0 at the coupling point)
    tc_coupling_point: float = 0.85  #: -, speed ratio turbine/pump at the coupling point
    neutral_drag: float = 1.5       #: N m, drag on the free-running input shaft in neutral at 90 degC
    neutral_turbine_slip: float = 0.03  #: -, turbine speed in neutral = (1 - slip) x idle speed
    tau_turbine: float = 0.6        #: s, spin-up time constant of the free turbine in neutral

    @property
    def cd_a(self) -> float:
        return self.c_d * self.frontal_area


@dataclass(frozen=True)
class ShiftParams:
    """Engine-speed based shift map with hysteresis (generic TCU logic, all assumptions).

    Upshift g -> g+1 when the input speed in gear g exceeds N_up(p) = n_up_light + (n_up_full - n_up_light) p,
    p = filtered pedal estimate 0..1. Downshift g -> g-1 when the input speed in gear g falls below
    hysteresis x N_up(p) x i_g / i_(g-1), i.e. at `hysteresis` times the vehicle speed of the matching
    upshift. With hysteresis < 1 the speed after any shift lies strictly between the two lines, so the
    schedule cannot hunt at constant pedal. A floor n_down_floor forces coast-down downshifts before
    the engine lugs; n_up_light x min(i_(g+1)/i_g) = 1600/1.5 = 1067 rpm > n_down_floor keeps hysteresis.
    Skip shifts (e.g. 8 -> 6 at kick-down) are one shift event; with the pedal released, downshifts are
    sequential. Shifts that reverse direction wait min_dwell after the previous shift.
    """

    n_up_light: float = 1600.0      #: rpm, upshift speed at zero pedal
    n_up_full: float = 5800.0       #: rpm, upshift speed at full pedal
    hysteresis: float = 0.80        #: -, downshift-to-upshift vehicle-speed ratio
    n_down_floor: float = 1000.0    #: rpm, downshift (coast-down) whenever the input speed falls below this
    coast_pedal: float = 0.02       #: -, below this pedal downshifts are sequential (one gear per shift)
    tau_pedal: float = 0.4          #: s, filter on the pedal estimate used by the schedule
    min_dwell: float = 1.0          #: s, min. time before a shift that reverses the previous direction
    dur_min: float = 0.35           #: s, gear-to-gear shift duration at zero pedal
    dur_pedal: float = 0.25         #: s, extra duration at full pedal (0.35..0.60 s)
    dur_engage: float = 0.40        #: s, neutral -> 1st / reverse engagement
    dur_disengage: float = 0.30     #: s, 1st -> neutral
    torque_phase: float = 0.4       #: -, fraction of a shift before the speed change (inertia phase) starts
    torque_dip: float = 0.35        #: -, input-torque reduction in the inertia phase of power-on upshifts
    neutral_after: float = 2.0      #: s at standstill before the TCU shifts to neutral (neutral-idle)
    engage_lead: float = 0.6        #: s, 1st/R engaged this long before the vehicle moves off
    v_stand: float = 0.05           #: m/s, below this the vehicle is at standstill


@dataclass(frozen=True)
class ThermalParams:
    """Lumped ATF/housing thermal model (assumptions)."""

    heat_capacity: float = 55e3     #: J/K, ATF (~9 l, 15 kJ/K) + housing (~22 kJ/K) + gears/shafts
    ua_exchanger: float = 60.0      #: W/K, coolant-to-ATF heat exchanger (warms the ATF from the engine)
    ua_ambient: float = 8.0         #: W/K, housing to ambient
    ua_cooler: float = 150.0        #: W/K, ATF cooler, opened by a thermostat around t_cooler_open
    t_cooler_open: float = 90.0     #: degC
    dt_cooler: float = 3.0          #: degC, width of the thermostat opening
    coolant_operating: float = 90.0  #: degC, engine coolant after warm-up
    tau_coolant: float = 400.0      #: s, first-order coolant warm-up after a cold start
    eta_gearbox: float = 0.96       #: -, share of transmitted power not lost *in the gearbox* (heat source)
    spin_torque_90: float = 2.0     #: N m, drag (spin) torque at the input at 90 degC, scales sqrt(nu)


@dataclass(frozen=True)
class CycleConditions:
    """Initial and ambient conditions of one drive."""

    t_ambient: float = 20.0         #: degC
    t_oil0: float = 20.0            #: degC, ATF at key-on (cold start = ambient)
    t_coolant0: float = 20.0        #: degC, engine coolant at key-on


def walther_viscosity(t_c: np.ndarray | float, p1=(40.0, 30.6), p2=(90.0, 8.0)) -> np.ndarray | float:
    """Kinematic viscosity (cSt) by Walther / ASTM D341 through two points: log log(nu+0.7) = A - B log T."""
    (t1, n1), (t2, n2) = p1, p2
    y1, y2 = math.log10(math.log10(n1 + 0.7)), math.log10(math.log10(n2 + 0.7))
    x1, x2 = math.log10(t1 + 273.15), math.log10(t2 + 273.15)
    b = (y1 - y2) / (x2 - x1)
    a = y1 + b * x1
    y = a - b * np.log10(np.asarray(t_c) + 273.15)
    return 10.0 ** (10.0 ** y) - 0.7


def engine_drag_torque(omega: float, vp: VehicleParams) -> float:
    """Negative torque of a motored engine at fuel cut-off (Heywood tfmep + closed-throttle pumping)."""
    n = omega * RPM / 1000.0
    fmep = (0.97 + 0.15 * n + 0.05 * n * n) * 1e5 + vp.p_pump_closed
    return -fmep * vp.displacement / (4.0 * math.pi)


def _smoothstep(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


@dataclass
class Truth:
    """Noise-free simulation result on the uniform grid t (s from the start of the drive)."""

    t: np.ndarray
    v: np.ndarray                   #: m/s, signed (negative = reversing)
    accel: np.ndarray               #: m/s^2
    grade: np.ndarray               #: rad
    gear: np.ndarray                #: int, gear reported by the TCU (target gear during a shift)
    engaged: np.ndarray             #: int, gear whose kinematics hold (source gear during a shift)
    shifting: np.ndarray            #: bool
    omega_in: np.ndarray            #: rad/s, input (turbine) shaft
    torque_in: np.ndarray           #: N m, input torque into the gearbox (negative = overrun/drag)
    angle_in: np.ndarray            #: rad, integrated input-shaft angle
    oil_temp: np.ndarray            #: degC
    pedal: np.ndarray               #: -, filtered pedal estimate used by the shift map
    lockup: np.ndarray              #: bool, converter locked
    shift_events: list = field(default_factory=list)  #: (t_start, duration, from_gear, to_gear)


def simulate(t: np.ndarray, v: np.ndarray, accel: np.ndarray, grade: np.ndarray,
             cond: CycleConditions, vp: VehicleParams = VehicleParams(), sp: ShiftParams = ShiftParams(),
             tp: ThermalParams = ThermalParams(), ratios: dict[int, float] | None = None) -> Truth:
    """Run driver/TCU/driveline/thermal model over a speed trace sampled on the uniform grid ``t``."""
    if ratios is None:
        ratios, _ = gear_ratios()
    n = len(t)
    dt = float(t[1] - t[0])
    k_kin = vp.final_drive / vp.wheel_radius

    # Future-motion lookahead: index of the next sample with |v| > v_stand, and its direction.
    moving = np.abs(v) > sp.v_stand
    next_move = np.full(n, n, dtype=np.int64)
    nxt = n
    for i in range(n - 1, -1, -1):
        if moving[i]:
            nxt = i
        next_move[i] = nxt
    lead = int(round(sp.engage_lead / dt))
    since_stop = int(round(sp.neutral_after / dt))

    out_gear = np.zeros(n, np.int64)
    out_eng = np.zeros(n, np.int64)
    out_shift = np.zeros(n, bool)
    out_w = np.zeros(n)
    out_T = np.zeros(n)
    out_oil = np.zeros(n)
    out_pedal = np.zeros(n)
    out_lock = np.zeros(n, bool)
    events = []

    target = 0          # reported gear
    engaged = 0         # gear whose kinematics hold outside/at the start of a shift
    shift = None        # (t0, dur, from, to)
    last_shift_end = -1e9
    stand_count = since_stop  # start of the drive counts as a long standstill (neutral at key-on)
    pedal = 0.0
    w = 0.0             # turbine at rest at key-on, spins up in neutral
    w_at_shift = 0.0
    lock_state = False  # converter lock-up clutch closed
    last_dir = 0        # direction of the last gear-to-gear shift (+1 up, -1 down)
    oil = cond.t_oil0
    ti = 0.0

    def w_kin(g: int, speed: float) -> float:
        return abs(speed) * k_kin * abs(ratios[g]) if g != 0 else 0.0

    def demand(g: int, i: int) -> tuple[float, float]:
        """(input torque demanded by the trace in gear g, wheel power) -- road-load force balance."""
        spd, direction = abs(v[i]), (1.0 if v[i] >= 0 else -1.0)
        dv = accel[i] * direction                        # d|v|/dt
        th = grade[i]
        m_eff = vp.mass + vp.j_wheels / vp.wheel_radius ** 2
        if g != 0:
            m_eff += vp.j_input * (k_kin * abs(ratios[g])) ** 2
        f_roll = vp.mass * vp.g * vp.f_r * math.cos(th) if spd > sp.v_stand else 0.0
        f = f_roll + 0.5 * vp.rho_air * vp.cd_a * spd * spd + vp.mass * vp.g * math.sin(th) * direction \
            + m_eff * dv
        if spd <= sp.v_stand and abs(dv) < 1e-3:
            f = 0.0                                       # held by the brakes
        if g == 0:
            return 0.0, f * spd
        t_wheel = f * vp.wheel_radius
        i_tot = vp.final_drive * abs(ratios[g])
        t_in = t_wheel / (i_tot * vp.eta_driveline) if t_wheel > 0 else t_wheel * vp.eta_driveline / i_tot
        return t_in, f * spd

    def coast_torque(g: int, omega: float) -> tuple[float, bool]:
        """Torque the engine side delivers with the pedal released; (torque, converter locked)."""
        if g >= 2 and omega > vp.lockup_min_speed and lock_state:
            return engine_drag_torque(omega, vp), True
        tq = vp.creep_torque * (vp.idle_speed - omega) / vp.idle_speed
        return max(min(tq, vp.creep_torque), -vp.overrun_open_max), False

    def in_gear_torque(g: int, i: int, omega: float) -> tuple[float, bool]:
        t_req, _ = demand(g, i)
        t_coast, locked = coast_torque(g, omega)
        t_cap = min(vp.t_in_max, vp.p_max / max(omega, 1e-6))   # torque and rated-power saturation
        return min(max(t_req, t_coast), t_cap), locked

    nu90 = float(walther_viscosity(90.0))

    for i in range(n):
        ti = float(t[i])
        spd = abs(v[i])
        stand = spd <= sp.v_stand
        stand_count = stand_count + 1 if stand else 0

        # ---- driver pedal estimate (demanded power / rated power), filtered -------------------------
        g_dem = target if target != 0 else 1
        _, p_wheel = demand(g_dem, i)
        pedal_raw = min(max(p_wheel / (vp.eta_driveline * vp.p_max), 0.0), 1.0)
        pedal += (pedal_raw - pedal) * min(dt / sp.tau_pedal, 1.0)

        # ---- TCU: gear selection ----------------------------------------------------------------------
        if shift is not None and ti >= shift[0] + shift[1] - 1e-9:
            engaged = shift[3]
            shift = None
            last_shift_end = ti
        if shift is None:
            want = target
            upcoming = next_move[i]
            starts_soon = upcoming < n and upcoming - i <= lead
            if stand:
                if starts_soon:
                    want = -1 if v[upcoming] < 0 else 1
                elif stand_count >= since_stop:
                    want = 0
                elif target > 1:
                    want = 1
            elif v[i] < 0:
                want = -1
            else:
                g = target if target > 0 else 1
                n_up = sp.n_up_light + (sp.n_up_full - sp.n_up_light) * pedal
                while g < 8 and w_kin(g, spd) * RPM > n_up:
                    g += 1
                while g > 1 and (w_kin(g, spd) * RPM < sp.hysteresis * n_up * ratios[g] / ratios[g - 1]
                                 or w_kin(g, spd) * RPM < sp.n_down_floor):
                    g -= 1
                while g < 8 and w_kin(g, spd) * RPM > sp.n_up_full:   # rev limit
                    g += 1
                if target > 0:
                    if g < target and pedal < sp.coast_pedal:
                        g = target - 1
                    reverses = (g - target) * last_dir < 0
                    if g != target and reverses and ti - last_shift_end < sp.min_dwell:
                        g = target
                want = g
            if want != target:
                if target == 0 or engaged == 0:
                    dur = sp.dur_engage
                elif want == 0:
                    dur = sp.dur_disengage
                elif (want < 0) != (target < 0):
                    dur = sp.dur_engage
                else:
                    dur = sp.dur_min + sp.dur_pedal * pedal
                if want > 0 and target > 0:
                    last_dir = 1 if want > target else -1
                shift = (ti, dur, engaged, want)
                w_at_shift = w
                events.append((ti, dur, engaged, want))
                target = want

        # ---- torque-converter lock-up clutch (gears >= 2, with speed hysteresis) ----------------------
        g_lock = engaged if shift is None else min(shift[2], shift[3]) if min(shift[2], shift[3]) > 0 else 0
        w_lock = w_kin(g_lock, spd) if g_lock > 0 else 0.0
        if g_lock < 2 or w_lock < vp.lockup_min_speed:
            lock_state = False
        elif w_lock > vp.lockup_min_speed + vp.lockup_hysteresis:
            lock_state = True

        # ---- input-shaft speed and torque -------------------------------------------------------------
        locked = False
        if shift is None:
            if engaged == 0:
                w_target = (1.0 - vp.neutral_turbine_slip) * vp.idle_speed
                w_new = w + (w_target - w) * min(dt / vp.tau_turbine, 1.0)
                visc = math.sqrt(float(walther_viscosity(oil)) / nu90)
                tq = vp.neutral_drag * visc + vp.j_input * (w_new - w) / dt
                w = w_new
            else:
                w = w_kin(engaged, spd)
                tq, locked = in_gear_torque(engaged, i, w)
        else:
            t0, dur, g_from, g_to = shift
            s = (ti - t0) / dur
            if g_to == 0:                       # disengagement: turbine freed, spins up toward idle
                w_target = (1.0 - vp.neutral_turbine_slip) * vp.idle_speed
                w_new = w + (w_target - w) * min(dt / vp.tau_turbine, 1.0)
                tq_from, _ = in_gear_torque(g_from, i, w) if g_from != 0 else (0.0, False)
                tq = (1.0 - _smoothstep(s)) * tq_from + _smoothstep(s) * vp.neutral_drag
                w = w_new
            elif g_from == 0:                   # engagement of 1st/R from neutral: turbine braked
                w = w_at_shift + (w_kin(g_to, spd) - w_at_shift) * _smoothstep(s)
                tq_to, _ = in_gear_torque(g_to, i, w)
                tq = (1.0 - _smoothstep(s)) * vp.neutral_drag + _smoothstep(s) * tq_to
            else:                               # gear-to-gear: torque phase, then inertia phase
                x = (s - sp.torque_phase) / (1.0 - sp.torque_phase)
                blend = _smoothstep(x)
                w_a, w_b = w_kin(g_from, spd), w_kin(g_to, spd)
                w = w_a + (w_b - w_a) * blend
                tq_a, lk_a = in_gear_torque(g_from, i, w_a)
                tq_b, lk_b = in_gear_torque(g_to, i, w_b)
                tq = tq_a + (tq_b - tq_a) * _smoothstep(s / sp.torque_phase) if s < sp.torque_phase else tq_b
                if g_to > g_from and tq > 0 and 0.0 < x < 1.0:  # power-on upshift: engine torque cut
                    tq *= 1.0 - sp.torque_dip * math.sin(math.pi * x)
                locked = lk_a and lk_b

        # ---- oil temperature: lumped first-order energy balance ---------------------------------------
        coolant = tp.coolant_operating - (tp.coolant_operating - cond.t_coolant0) * math.exp(-ti / tp.tau_coolant)
        nu = float(walther_viscosity(oil))
        p_spin = tp.spin_torque_90 * math.sqrt(nu / nu90) * w
        p_gear = (1.0 - tp.eta_gearbox) * abs(tq * w)
        p_conv = 0.0
        if target != 0 and not locked and tq > 0:
            w_engine = max(w + vp.slip_coeff * math.sqrt(tq), vp.idle_speed)
            nu_sr = min(w / w_engine, 1.0)   # speed ratio turbine/pump
            tr = max(vp.tc_stall_ratio - (vp.tc_stall_ratio - 1.0) * nu_sr / vp.tc_coupling_point, 1.0)
            p_conv = max(tq / tr * w_engine - tq * w, 0.0)   # open-converter slip power -> ATF
        q_in = p_spin + p_gear + p_conv + tp.ua_exchanger * (coolant - oil)
        opening = 1.0 / (1.0 + math.exp(-(oil - tp.t_cooler_open) / tp.dt_cooler))
        q_out = (tp.ua_ambient + tp.ua_cooler * opening) * (oil - cond.t_ambient)
        oil += (q_in - q_out) * dt / tp.heat_capacity

        out_gear[i] = target
        out_eng[i] = engaged if shift is None else shift[2]
        out_shift[i] = shift is not None
        out_w[i] = w
        out_T[i] = tq
        out_oil[i] = oil
        out_pedal[i] = pedal
        out_lock[i] = locked

    angle = np.concatenate([[0.0], np.cumsum(0.5 * (out_w[1:] + out_w[:-1]) * dt)])
    return Truth(t=t, v=v, accel=accel, grade=grade, gear=out_gear, engaged=out_eng, shifting=out_shift,
                 omega_in=out_w, torque_in=out_T, angle_in=angle, oil_temp=out_oil, pedal=out_pedal,
                 lockup=out_lock, shift_events=events)


def params_dict(vp: VehicleParams, sp: ShiftParams, tp: ThermalParams, cond: CycleConditions) -> dict:
    return {"vehicle": asdict(vp), "shift": asdict(sp), "thermal": asdict(tp), "conditions": asdict(cond)}
