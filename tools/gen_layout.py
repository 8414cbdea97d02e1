# Generates dynamics/layout.py and profiles/saab-9-3.toml from one table: python3 tools/gen_layout.py
import os

ROOT = os.path.dirname(os.path.dirname(os.path.realpath(__file__)))
STATE = [
 ("X","m","world x of the COG (ISO 8855 earth-fixed, z up)"),
 ("Y","m","world y of the COG"),
 ("YAW","rad","heading, positive to the left"),
 ("VX","m/s","body-frame longitudinal velocity"),
 ("VY","m/s","body-frame lateral velocity, positive left"),
 ("WZ","rad/s","yaw rate"),
 ("ROLL","rad","roll angle about the roll axis, positive right side down"),
 ("ROLL_RATE","rad/s","roll rate"),
 ("PITCH","rad","pitch angle about the pitch axis, positive nose down"),
 ("PITCH_RATE","rad/s","pitch rate"),
 ("OMEGA1","rad/s","wheel spin rate, front left"),
 ("OMEGA2","rad/s","wheel spin rate, front right"),
 ("OMEGA3","rad/s","wheel spin rate, rear left"),
 ("OMEGA4","rad/s","wheel spin rate, rear right"),
 ("KAPPA1","-","transient longitudinal slip (tyre deflection / relaxation length), wheel 1"),
 ("KAPPA2","-","transient longitudinal slip, wheel 2"),
 ("KAPPA3","-","transient longitudinal slip, wheel 3"),
 ("KAPPA4","-","transient longitudinal slip, wheel 4"),
 ("ALPHA1","-","transient lateral slip (tan of slip angle), wheel 1"),
 ("ALPHA2","-","transient lateral slip, wheel 2"),
 ("ALPHA3","-","transient lateral slip, wheel 3"),
 ("ALPHA4","-","transient lateral slip, wheel 4"),
 ("DELTA_INT","rad","steering column filter state (eq 6.1)"),
 ("SLOPE_D","rad","filtered road slope (eq 2.1)"),
 ("BANK_D","rad","filtered road bank (eq 2.1)"),
 ("SPIN1","rad","wheel rotation angle, wheel 1 (graphics)"),
 ("SPIN2","rad","wheel rotation angle, wheel 2"),
 ("SPIN3","rad","wheel rotation angle, wheel 3"),
 ("SPIN4","rad","wheel rotation angle, wheel 4"),
 ("AX_MEM","m/s^2","longitudinal acceleration of the previous step (load-transfer memory)"),
 ("AY_MEM","m/s^2","lateral acceleration of the previous step (load-transfer memory)"),
 ("TIME","s","simulation time"),
]
INPUT = [
 ("STEER_SW","rad","steering-wheel angle, positive left, [-6, 6]"),
 ("STEER_SW_RATE","rad/s","steering-wheel angle rate"),
 ("THROTTLE","-","throttle pedal [0, 1]"),
 ("BRAKE_KPA","kPa","brake pressure at the master cylinder [0, 17000]"),
 ("CLUTCH","-","clutch pedal [0, 1], 1 = pressed"),
 ("GEAR","-","selected gear: -1 reverse, 0 neutral, 1..5"),
 ("SLOPE","rad","road slope, positive uphill"),
 ("BANK","rad","road bank, positive right side lower (about +x)"),
 ("MU1","-","road friction coefficient, wheel 1"),
 ("MU2","-","road friction coefficient, wheel 2"),
 ("MU3","-","road friction coefficient, wheel 3"),
 ("MU4","-","road friction coefficient, wheel 4"),
 ("FEXT_X","N","external force at the COG, body x"),
 ("FEXT_Y","N","external force at the COG, body y"),
 ("FEXT_Z","N","external force at the COG, body z"),
 ("MEXT_X","N m","external moment about body x (roll)"),
 ("MEXT_Y","N m","external moment about body y (pitch)"),
 ("MEXT_Z","N m","external moment about body z (yaw)"),
]
OUTPUT = [
 ("VX","m/s","body-frame longitudinal velocity"),("VY","m/s","body-frame lateral velocity"),("VZ","m/s","vertical velocity of the COG (eq 3.20, closed form)"),
 ("AX","m/s^2","longitudinal acceleration (eq 3.5)"),("AY","m/s^2","lateral acceleration (eq 3.10)"),("AZ","m/s^2","vertical acceleration (eq 3.21, closed form)"),
 ("WX","rad/s","roll rate"),("WY","rad/s","pitch rate"),("WZ","rad/s","yaw rate"),
 ("ALPHA_X","rad/s^2","roll acceleration"),("ALPHA_Y","rad/s^2","pitch acceleration"),("ALPHA_Z","rad/s^2","yaw acceleration"),
 ("ROLL","rad","roll angle"),("PITCH","rad","pitch angle"),("Z","m","COG height above the road (eq 3.19)"),
 ("X","m","world x"),("Y","m","world y"),("YAW","rad","heading"),
 ("FSX","m/s^2","specific force at the COG, body x"),("FSY","m/s^2","specific force, body y"),("FSZ","m/s^2","specific force, body z"),
 ("STW_TORQUE","N m","steering-wheel torque, positive turns the wheel left"),
 ("ENGINE_RPM","rpm","engine speed"),("ENGINE_TORQUE","N m","engine torque at the flywheel"),
 ("ENGINE_SPEED","rad/s","engine speed"),("GEAR","-","gear applied"),
 ("SPEED","m/s","speed over ground"),
 ("FZ1","N","vertical load, wheel 1"),("FZ2","N","vertical load, wheel 2"),("FZ3","N","vertical load, wheel 3"),("FZ4","N","vertical load, wheel 4"),
 ("FX1","N","longitudinal tyre force (wheel frame), wheel 1"),("FX2","N","longitudinal tyre force, wheel 2"),("FX3","N","longitudinal tyre force, wheel 3"),("FX4","N","longitudinal tyre force, wheel 4"),
 ("FY1","N","lateral tyre force (wheel frame), wheel 1"),("FY2","N","lateral tyre force, wheel 2"),("FY3","N","lateral tyre force, wheel 3"),("FY4","N","lateral tyre force, wheel 4"),
 ("MZ1","N m","aligning torque, wheel 1"),("MZ2","N m","aligning torque, wheel 2"),("MZ3","N m","aligning torque, wheel 3"),("MZ4","N m","aligning torque, wheel 4"),
 ("OMEGA1","rad/s","wheel spin, wheel 1"),("OMEGA2","rad/s","wheel spin, wheel 2"),("OMEGA3","rad/s","wheel spin, wheel 3"),("OMEGA4","rad/s","wheel spin, wheel 4"),
 ("SLIP_X1","-","longitudinal slip (eq 4.1, corrected), wheel 1"),("SLIP_X2","-","longitudinal slip, wheel 2"),("SLIP_X3","-","longitudinal slip, wheel 3"),("SLIP_X4","-","longitudinal slip, wheel 4"),
 ("SLIP_Y1","-","lateral slip (eq 4.2, corrected), wheel 1"),("SLIP_Y2","-","lateral slip, wheel 2"),("SLIP_Y3","-","lateral slip, wheel 3"),("SLIP_Y4","-","lateral slip, wheel 4"),
 ("DELTA1","rad","road-wheel steer angle, wheel 1"),("DELTA2","rad","steer angle, wheel 2"),("DELTA3","rad","steer angle, wheel 3"),("DELTA4","rad","steer angle, wheel 4"),
 ("TDRIVE1","N m","drive torque, wheel 1"),("TDRIVE2","N m","drive torque, wheel 2"),("TDRIVE3","N m","drive torque, wheel 3"),("TDRIVE4","N m","drive torque, wheel 4"),
 ("TBRAKE1","N m","brake torque applied, wheel 1"),("TBRAKE2","N m","brake torque, wheel 2"),("TBRAKE3","N m","brake torque, wheel 3"),("TBRAKE4","N m","brake torque, wheel 4"),
 ("SLOPE_D","rad","filtered slope"),("BANK_D","rad","filtered bank"),
 ("STEER_SW","rad","steering-wheel angle applied"),("THROTTLE","-","throttle applied"),("BRAKE_KPA","kPa","brake pressure applied"),("CLUTCH","-","clutch applied"),
 ("F_DRAG","N","aerodynamic drag (eq 3.6)"),("F_ROLL","N","rolling resistance (eq 3.7, corrected)"),
]
# (section, name, unit, description, saab default)
PARAM = [
 ("chassis","mass","kg","vehicle mass m",1750.0),
 ("chassis","l1","m","COG to front axle L1",1.07),
 ("chassis","l2","m","COG to rear axle L2",1.605),
 ("chassis","track_front","m","front track width TW_f",1.517),
 ("chassis","track_rear","m","rear track width TW_r",1.505),
 ("chassis","cog_height","m","COG height above ground COG_z",0.543),
 ("chassis","ix","kg m^2","roll moment of inertia I_x",540.0),
 ("chassis","iy","kg m^2","pitch moment of inertia I_y",2398.0),
 ("chassis","iz","kg m^2","yaw moment of inertia I_z",2617.0),
 ("chassis","frontal_area","m^2","frontal area A_f",2.17),
 ("chassis","drag_coefficient","-","drag coefficient C_drag",0.3),
 ("chassis","rolling_resistance","-","rolling resistance coefficient f_r",0.0164),
 ("chassis","wheel_inertia","kg m^2","spin inertia of one wheel and tyre I_tire",1.0),
 ("chassis","wheel_radius","m","tyre nominal radius r_nom",0.316),
 ("chassis","air_density","kg/m^3","air density rho_air",1.225),
 ("chassis","gravity","m/s^2","gravitational acceleration g",9.81),
 ("suspension","roll_centre_front","m","front roll centre height",0.045),
 ("suspension","roll_centre_rear","m","rear roll centre height",0.101),
 ("suspension","spring_front","N/m","front suspension spring rate (per wheel)",30800.0),
 ("suspension","spring_rear","N/m","rear suspension spring rate (per wheel)",28900.0),
 ("suspension","damper_front","N s/m","front shock absorber damping (per wheel)",4500.0),
 ("suspension","damper_rear","N s/m","rear shock absorber damping (per wheel)",3500.0),
 ("suspension","arb_diameter_front","m","front anti-roll bar diameter d_f",0.022),
 ("suspension","arb_diameter_rear","m","rear anti-roll bar diameter d_r",0.013),
 ("suspension","arb_length_front","m","front anti-roll bar length",0.9),
 ("suspension","arb_length_rear","m","rear anti-roll bar length",0.8),
 ("suspension","arb_lever_front","m","front anti-roll bar lever arm",0.25),
 ("suspension","arb_lever_rear","m","rear anti-roll bar lever arm",0.30),
 ("suspension","arb_shear_modulus","Pa","anti-roll bar shear modulus G",84e9),
 ("suspension","pitch_axis_depth","m","distance of the pitch axis below the COG d_pitch",0.25),
 ("steering","steering_ratio","-","steering ratio SR",15.9),
 ("steering","servo_assist","-","servo assistance coefficient C_servo (scales the aligning-torque feedback)",0.6),
 ("steering","toe_front","rad","front static toe-in angle (0.3 deg)",0.005235987755982988),
 ("steering","toe_rear","rad","rear static toe-in angle (0.25 deg)",0.004363323129985824),
 ("steering","steering_arm","m","steering arm lever",0.22),
 ("steering","pinion_radius","m","steering pinion radius",0.05),
 ("steering","compliance_fy_front","rad/N","lateral-force compliance steer, front",1.2217e-6),
 ("steering","compliance_fy_rear","rad/N","lateral-force compliance steer, rear",5.2360e-7),
 ("steering","compliance_mz_front","rad/(N m)","aligning-torque compliance steer, front",2.7925e-5),
 ("steering","compliance_mz_rear","rad/(N m)","aligning-torque compliance steer, rear",8.7267e-6),
 ("steering","roll_steer_front","rad/rad","roll steer coefficient, front (understeer positive)",0.1),
 ("steering","roll_steer_rear","rad/rad","roll steer coefficient, rear (understeer positive)",0.04),
 ("steering","column_lead","s","steering column lead D_sw (eq 6.2)",0.03),
 ("steering","column_filter","s","steering column filter time constant f_sw (eq 6.1)",0.09),
 ("steering","stw_damping","N m s/rad","steering-wheel damping (eq 6.7, printed gain 1 x C_servo)",0.6),
 ("steering","stw_friction","N m","steering-wheel Coulomb friction (eq 6.8, 1.75 x C_servo)",1.05),
 ("steering","stw_friction_rate","rad/s","steering-wheel rate at which friction reaches 76 % (tanh width)",0.1),
 ("steering","rear_steer_ratio","-","rear-wheel steer angle per front steer angle (0 = off; the thesis' option)",0.0),
 ("driveline","efficiency","-","transmission efficiency eta_trans",0.95),
 ("driveline","gear_reverse","-","reverse gear ratio (magnitude; not in the thesis)",3.29),
 ("driveline","gear_1","-","1st gear ratio",3.26),
 ("driveline","gear_2","-","2nd gear ratio",1.76),
 ("driveline","gear_3","-","3rd gear ratio",1.179),
 ("driveline","gear_4","-","4th gear ratio",0.894),
 ("driveline","gear_5","-","5th gear ratio",0.66),
 ("driveline","final_drive","-","final drive ratio i_final",4.05),
 ("driveline","front_torque_share","-","share of drive torque to the front axle: 1 FWD, 0 RWD, between AWD",1.0),
 ("driveline","idle_speed","rad/s","engine idle (minimum) speed (eq 7.4-7.5: 73)",73.0),
 ("driveline","max_speed","rad/s","engine maximum speed (eq 7.5: 680)",680.0),
 ("driveline","limiter_speed","rad/s","rev-limiter centre (eq 7.9: 677)",677.0),
 ("driveline","limiter_width","rad/s","rev-limiter tanh width (eq 7.9 corrected; >= 15 for the integrator)",15.0),
 ("driveline","torque_max_c3","N m s^3","full-load torque map cubic coefficient (eq 7.1)",2.1486e-6),
 ("driveline","torque_max_c2","N m s^2","full-load torque map quadratic coefficient (eq 7.1 corrected: -3.739e-3)",-3.7390514e-3),
 ("driveline","torque_max_c1","N m s","full-load torque map linear coefficient (eq 7.1)",1.8250297732),
 ("driveline","torque_min_c2","N m s^2","closed-throttle torque map quadratic coefficient (eq 7.2)",2.152813e-4),
 ("driveline","torque_min_c1","N m s","closed-throttle torque map linear coefficient (eq 7.2)",-0.2413794863),
 ("driveline","engine_inertia","kg m^2","engine and flywheel inertia, reflected to the driven wheels when the clutch is closed (not in thesis; typical 2.0 l value)",0.2),
 ("driveline","clutch_threshold","-","clutch pedal travel at which the clutch is open (eq 7.5, 7.7)",0.5),
 ("driveline","engine_brake_fade","rad/s","engine braking fades to zero over this band above idle",50.0),
 ("brakes","disc_diameter_front","m","front brake disc diameter",0.302),
 ("brakes","disc_diameter_rear","m","rear brake disc diameter",0.292),
 ("brakes","pad_friction","-","disc-pad friction coefficient C_f_pad",0.35),
 ("brakes","pad_area","m^2","brake pad area",7e-3),
 ("brakes","piston_diameter","m","calliper piston diameter",0.06),
 ("brakes","rear_pressure_limit","kPa","rear limiting valve pressure",7000.0),
 ("road","road_filter_time_constant","s","time constant K_d_road of the slope/bank filter (eq 2.1)",0.2),
]
BRUSH = [  # (name, unit, description, saab default): schemas.profile.BrushTire, the [tire] table
 ("thread_stiffness","-","brush normalised thread stiffness C (per unit slip; C F_z is the slip stiffness)",30.0),
 ("contact_length","m","contact patch length a",0.1),
 ("caster_offset","m","caster offset dc",0.03),
 ("sliding_friction_ratio","-","sliding to static friction ratio mu_v",0.8),
 ("relaxation_length","m","relaxation length rlxlen",0.316),
 ("min_slip_speed","m/s","v_min in slip denominators (eqs 4.1-4.2 corrected)",0.1),
 ("low_speed_damping","s/m","low-speed slip damping d0 (Pacejka TVD 8.6): adds d0 * slip velocity to the transient slip below the fade speed",0.13),
 ("low_speed_fade","m/s","speed above which the low-speed slip damping is zero",2.0),
]
# --- per-axle tyre parameter blocks (packed by schemas/packing.py from the axle's tyre spec) ---
# p[P_TIRE_F0 + k] front axle (wheels 1, 2), p[P_TIRE_R0 + k] rear axle (wheels 3, 4); k = TB_* for the
# entries every model has, then the model's own coefficients at the offsets BR_* / MF_* / SIM_*.
TIRE_MODELS = ["brush", "magic-formula", "similarity"]  # id = index (layout.TIRE_*)
TB = [
 ("MODEL","-","tyre model id: TIRE_BRUSH 0, TIRE_MAGIC_FORMULA 1, TIRE_SIMILARITY 2"),
 ("RLX_X","m","longitudinal relaxation length (constant; MF 5.2/6.1 files give a load-dependent one, see MF_RLX_MODE)"),
 ("RLX_Y","m","lateral relaxation length (constant; see MF_RLX_MODE)"),
 ("VMIN","m/s","v_min in the slip denominators (eqs 4.1-4.2 corrected)"),
 ("D0","s/m","low-speed slip damping d0 (Pacejka TVD 8.6)"),
 ("VFADE","m/s","speed above which the low-speed slip damping is zero"),
 ("CEQ","-","normalised slip stiffness C_eq of the deflection limit 3 mu / C_eq (brush: C)"),
 ("SIDE","-","side the coefficients describe: +1 left, -1 right, 0 symmetric (right-hand wheels mirror a left tyre)"),
]
BR = [
 ("C","-","brush normalised thread stiffness C"),
 ("A","m","brush contact patch length a"),
 ("DC","m","brush caster offset dc"),
 ("MUV","-","brush sliding to static friction ratio mu_v"),
]
SIM = [
 ("FZ0","N","similarity: reference load F_z0 of the reference curves"),
 ("MUX","-","similarity: longitudinal peak friction at F_z0 (road mu 1)"),
 ("MUY","-","similarity: lateral peak friction at F_z0 (road mu 1)"),
 ("DMUX","-","similarity: variation of the longitudinal friction with dfz = (F_z - F_z0)/F_z0"),
 ("DMUY","-","similarity: variation of the lateral friction with dfz"),
 ("CX","-","similarity: shape factor of the longitudinal reference curve"),
 ("CY","-","similarity: shape factor of the lateral reference curve"),
 ("EX","-","similarity: curvature factor of the longitudinal reference curve"),
 ("EY","-","similarity: curvature factor of the lateral reference curve"),
 ("KX","-","similarity: longitudinal slip stiffness per load C_Fk / F_z at F_z0"),
 ("DKX","-","similarity: variation of C_Fk / F_z with dfz"),
 ("KY1","-","similarity: cornering stiffness C_Fa = KY1 F_z0 sin(2 atan(F_z / (KY2 F_z0)))"),
 ("KY2","-","similarity: load (per F_z0) of the largest cornering stiffness"),
 ("T0","m","similarity: pneumatic trail at zero slip at F_z0"),
 ("DT","-","similarity: variation of the trail with dfz"),
 ("CT","-","similarity: shape factor of the trail decay with the normalised slip"),
 ("BT","-","similarity: stiffness factor of the trail decay with the normalised slip"),
 ("UMX","-","similarity: normalised slip at the peak of the longitudinal reference curve (derived)"),
 ("UMY","-","similarity: normalised slip at the peak of the lateral reference curve (derived)"),
]
MF_FLAGS = [
 ("VERSION","-","Magic Formula equations: 52 (MF 5.2 / PAC2002) or 61 (MF 6.1 / 6.2)"),
 ("COMBINED","-","combined slip: 0 weighting functions G (TVD eqs 4.E50-4.E67), 1 similarity (normalised slip, TVD 4.2.2)"),
 ("RLX_MODE","-","relaxation lengths: 0 constant (TB_RLX_*), 1 MF 5.2 PTX*/PTY* (load dependent), 2 MF 6.1 K / carcass stiffness"),
 ("XPX","-","B kappa at the peak of the pure-slip Fx curve at the nominal load (similarity combination)"),
 ("XPY","-","B alpha at the peak of the pure-slip Fy curve at the nominal load (similarity combination)"),
 ("DPI","-","inflation pressure deviation (p_i - p_i0) / p_i0 (MF 6.1; 0 for MF 5.2)"),
 ("R0","m","unloaded radius UNLOADED_RADIUS"),
 ("CFX","N/m","longitudinal carcass stiffness LONGITUDINAL_STIFFNESS (MF 6.1 relaxation length)"),
 ("CFY","N/m","lateral carcass stiffness LATERAL_STIFFNESS (MF 6.1 relaxation length)"),
]
MF_NAMES = ("FNOMIN LONGVL LFZO LCX LMUX LEX LKX LHX LVX LCY LMUY LEY LKY LHY LVY LTR LRES LXAL LYKA LVYKA LS "
 "LSGKP LSGAL LMX LVMX LMY "
 "PCX1 PDX1 PDX2 PEX1 PEX2 PEX3 PEX4 PKX1 PKX2 PKX3 PHX1 PHX2 PVX1 PVX2 PPX1 PPX2 PPX3 PPX4 "
 "RBX1 RBX2 RCX1 REX1 REX2 RHX1 PTX1 PTX2 PTX3 "
 "PCY1 PDY1 PDY2 PEY1 PEY2 PEY3 PKY1 PKY2 PKY4 PHY1 PHY2 PVY1 PVY2 PPY1 PPY2 PPY3 PPY4 "
 "RBY1 RBY2 RBY3 RCY1 REY1 REY2 RHY1 RHY2 RVY1 RVY2 RVY4 RVY5 RVY6 PTY1 PTY2 "
 "QBZ1 QBZ2 QBZ3 QBZ9 QBZ10 QCZ1 QDZ1 QDZ2 QDZ6 QDZ7 QEZ1 QEZ2 QEZ3 QEZ4 QHZ1 QHZ2 SSZ1 SSZ2 PPZ1 "
 "QSX1 QSX3 QSX4 QSX5 QSX6 QSX8 QSX9 QSY1 QSY2 QSY3 QSY4 QSY7 QSY8").split()
_MF_UNITS = {"FNOMIN": "N", "LONGVL": "m/s"}
MF = MF_FLAGS + [(n, _MF_UNITS.get(n, "-"), f"Magic Formula coefficient {n} (TNO .tir name)") for n in MF_NAMES]
N_TIRE_COEF = max(len(BR), len(SIM), len(MF))
N_TB = len(TB) + N_TIRE_COEF
TB_NAMES = [r[0].lower() for r in TB] + [f"coef{k}" for k in range(N_TIRE_COEF)]
TB_UNITS = [r[1] for r in TB] + ["-"] * N_TIRE_COEF
TB_DOCS = [r[2] for r in TB] + [f"model coefficient {k} (BR_* / MF_* / SIM_* offsets)" for k in range(N_TIRE_COEF)]


def tyre_layout(out, start):
    out.append("# --- per-axle tyre blocks (packed by schemas/packing.py from the axle's tyre spec) ---")
    out.append("# front axle (wheels 1, 2): p[P_TIRE_F0 + k], rear axle (wheels 3, 4): p[P_TIRE_R0 + k]")
    out.append(f"P_TIRE_F0 = {start}")
    out.append(f"P_TIRE_R0 = {start + N_TB}")
    out.append(f"P_TIRE_MODEL_F = {start}  # [-] front tyre model id (TIRE_*)")
    out.append(f"P_TIRE_MODEL_R = {start + N_TB}  # [-] rear tyre model id (TIRE_*)")
    out.append(f"N_TB = {N_TB}  # entries per axle block")
    out.append(f"N_TIRE_COEF = {N_TIRE_COEF}  # model coefficients per block (the largest model's count)")
    for i, (n, u, d) in enumerate(TB):
        out.append(f"TB_{n} = {i}  # [{u}] {d}")
    out.append(f"TB_COEF = {len(TB)}  # first model coefficient")
    for prefix, rows in (("BR_", BR), ("SIM_", SIM), ("MF_", MF)):
        for j, (n, u, d) in enumerate(rows):
            out.append(f"{prefix}{n} = {len(TB) + j}  # [{u}] {d}")
    out.append("MF_COEFFICIENT_NAMES = (" + ", ".join(repr(n) for n in MF_NAMES) + ",)")
    for i, n in enumerate(TIRE_MODELS):
        out.append(f"TIRE_{n.upper().replace('-', '_')} = {i}")
    out.append("TIRE_MODEL_NAMES = (" + ", ".join(repr(n) for n in TIRE_MODELS) + ",)")
    out.append("# the [tire] fields of the brush tyre (schemas.profile.BrushTire), packed into BR_* / TB_*")
    out.append("BRUSH_NAMES = (" + ", ".join(repr(r[0]) for r in BRUSH) + ",)")
    out.append("BRUSH_UNITS = (" + ", ".join(repr(r[1]) for r in BRUSH) + ",)")
    out.append("BRUSH_DOCS = (" + ", ".join(repr(r[2]) for r in BRUSH) + ",)")


DERIVED = [
 ("WHEELBASE","m","L1 + L2"),
 ("ROLL_AXIS_HEIGHT","m","roll axis height under the COG (eq 5.1, linear)"),
 ("D_ROLL","m","COG to roll axis distance (eq 5.1)"),
 ("K_ARB_F","N m/rad","front anti-roll bar roll stiffness (eq 5.3, thesis form)"),
 ("K_ARB_R","N m/rad","rear anti-roll bar roll stiffness (eq 5.6, thesis form)"),
 ("K_ROLL_F","N m/rad","front roll stiffness (eq 5.2)"),
 ("K_ROLL_R","N m/rad","rear roll stiffness (eq 5.5)"),
 ("D_ROLL_F","N m s/rad","front roll damping (eq 5.8 corrected: D TW^2/2)"),
 ("D_ROLL_R","N m s/rad","rear roll damping (eq 5.9 corrected)"),
 ("K_PITCH","N m/rad","pitch stiffness (eq 5.12 corrected: 2(Kf L1^2 + Kr L2^2))"),
 ("D_PITCH","N m s/rad","pitch damping (eq 5.13 corrected)"),
 ("BRAKE_GAIN_F","N m/kPa","front brake torque per kPa (eq 8.4 printed gain)"),
 ("BRAKE_GAIN_R","N m/kPa","rear brake torque per kPa (eq 8.5 printed gain)"),
]
out = ['"""Named index constants for the state, input, output and parameter vectors.',
 '',
 'Generated from one table; every entry carries its unit. ISO 8855 axes (x forward, y left, z up),',
 'SI units; wheels 1 front-left, 2 front-right, 3 rear-left, 4 rear-right.',
 'This module is plain Python (numba reads the integers as compile-time constants).',
 '"""', '']
def block(prefix, rows, title):
    out.append(f"# --- {title} ---")
    for i,(n,u,d) in enumerate(rows):
        out.append(f"{prefix}{n} = {i}  # [{u}] {d}")
    out.append(f"N_{prefix[:-1]} = {len(rows)}")
    out.append(f"{prefix}NAMES = (" + ", ".join(repr(r[0].lower()) for r in rows) + ",)")
    out.append(f"{prefix}UNITS = (" + ", ".join(repr(r[1]) for r in rows) + ",)")
    out.append(f"{prefix}DOCS = (" + ", ".join(repr(r[2]) for r in rows) + ",)")
    out.append("")
block("S_", STATE, "state vector x")
block("U_", INPUT, "input vector u (thesis Table 2.1, plus external moments)")
block("Y_", OUTPUT, "output vector y (thesis Table 2.2 and secondary outputs)")
out.append("# --- parameter vector p: profile parameters (packed by schemas/packing.py) ---")
for i,(s,n,u,d,v) in enumerate(PARAM):
    out.append(f"P_{n.upper()} = {i}  # [{u}] {s}: {d}")
out.append(f"N_PROFILE_PARAMS = {len(PARAM)}")
tyre_layout(out, len(PARAM))
D0 = len(PARAM) + 2 * N_TB
out.append("# derived parameters, filled by dynamics.model.derive_parameters")
for j,(n,u,d) in enumerate(DERIVED):
    out.append(f"P_{n} = {D0+j}  # [{u}] {d}")
out.append(f"N_P = {D0+len(DERIVED)}")
out.append("P_SECTIONS = (" + ", ".join(repr(r[0]) for r in PARAM) + ",)")
blk = [f"tire_{ax}.{n}" for ax in ("front", "rear") for n in TB_NAMES]
blk_u = [u for ax in ("front", "rear") for u in TB_UNITS]
blk_d = [d for ax in ("front", "rear") for d in TB_DOCS]
out.append("P_NAMES = (" + ", ".join([repr(r[1]) for r in PARAM] + [repr(n) for n in blk] + [repr(r[0].lower()) for r in DERIVED]) + ",)")
out.append("P_UNITS = (" + ", ".join([repr(r[2]) for r in PARAM] + [repr(u) for u in blk_u] + [repr(r[1]) for r in DERIVED]) + ",)")
out.append("P_DOCS = (" + ", ".join([repr(r[3]) for r in PARAM] + [repr(d) for d in blk_d] + [repr(r[2]) for r in DERIVED]) + ",)")
out.append("")
open(ROOT + "/dynamics/layout.py","w").write("\n".join(out)+"\n")
# saab toml
sec = None; t = ['# Saab 9-3 (2.0T, 5-speed manual): parameters of thesis Appendix A', '# ("A Vehicle Dynamics Model for Driving Simulators", Chalmers/VTI 2012), SI units.', '# Values not in the thesis are marked "not in thesis" with the reason.', '', 'name = "saab-9-3"', 'description = "Saab 9-3 2.0T, thesis Appendix A (validated against VTI test-track data)"', '']
for s,n,u,d,v in PARAM:
    if s != sec:
        if sec == "chassis":  # the tyre table sits where the thesis has it, after the chassis
            t.append(""); t.append("[tire]"); t.append('model = "brush"')
            for bn,bu,bd,bv in BRUSH:
                t.append(f"{bn} = {bv!r}  # [{bu}] {bd}")
        t.append(""); t.append(f"[{s}]")
        sec = s
    t.append(f"{n} = {v!r}  # [{u}] {d}")
t += ["", "[cabin]", "head_point = [-0.28, 0.37, 0.60]  # [m] driver's head from the COG (x fwd, y left, z up); estimate, not in thesis",
      "body_width = 1.762  # [m] overall width, Saab 9-3 sedan 2003 (maker's data, not in thesis)",
      "body_length = 4.635  # [m] overall length, Saab 9-3 sedan 2003 (maker's data, not in thesis)",
      "front_overhang = 0.91  # [m] front bumper ahead of the front axle (estimate)"]
open(ROOT + "/profiles/saab-9-3.toml","w").write("\n".join(t)+"\n")
print(len(PARAM), len(DERIVED))
