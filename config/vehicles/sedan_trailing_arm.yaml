# Mid-size FWD sedan: MacPherson strut front / semi-trailing arm rear.
# Variant of sedan_macpherson (same body and front end) with an independent trailing-arm rear
# (SPEC section 3). Every value is a plausible mid-size sedan value, derivation in the comment.
# Frames (docs/ARCHITECTURE.md): design frame x forward, y left, z up, origin on the ground
# midway between the front wheel centres, at design ride height; hardpoints LEFT side, metres.
# Targets: total mass 1450 kg, 61/39 static front/rear, wheelbase 2.70 m, track 1.50 m,
# ride frequency 1.25 Hz front / 1.45 Hz rear, damping ratio 0.30, steering ratio 16:1.
name: sedan_trailing_arm
description: "Mid-size FWD sedan, MacPherson front / semi-trailing arm rear (variant of sedan_macpherson)"

chassis:
  # sprung = 1450 total - 2 x 42 (front unsprung) - 2 x 38 (rear unsprung) = 1290 kg
  mass: 1290.0                  # sprung mass, kg
  # x: front sprung load 0.61*1450 - 84 = 800.5 kg -> x_cg = -2.70*(1 - 800.5/1290) = -1.025 m
  # z: 0.58 m sprung -> 0.54 m total CG height with the unsprung masses at wheel-centre height
  cg: [-1.025, 0.0, 0.58]       # sprung CG in design frame, m
  # radii of gyration ~0.62 / 1.21 / 1.27 m (typical sedan values; cf. CommonRoad BMW 320i
  # 207/1566/1792 kg m^2 for a 966 kg sprung mass, scaled by mass)
  inertia: {ixx: 480.0, iyy: 1850.0, izz: 2050.0, ixy: 0.0, ixz: 0.0, iyz: 0.0}   # about sprung CG, kg m^2

imu:
  position: [-1.025, 0.0, 0.58] # IMU at the sprung CG, design frame, m

axles:
  front:
    steered: true               # rack and pinion
    suspension:
      type: macpherson
      hardpoints:               # LEFT side, design frame, m
        lower_arm_front:  [ 0.020, 0.360, 0.120]   # lower arm front bush (chassis)
        lower_arm_rear:   [-0.300, 0.380, 0.130]   # lower arm rear bush (chassis)
        lower_ball_joint: [ 0.005, 0.700, 0.130]   # L: arm outer ball joint
        # T: strut top mount. Kingpin L->T: 12.2 deg inclination, 3.5 deg caster,
        # scrub radius +22 mm at the ground, mechanical trail ~8 mm
        strut_top:        [-0.035, 0.560, 0.780]
        # rack behind the axle (rear steer). Inner point placed (Nelder-Mead on the exact
        # kinematics) for small bump steer: toe change ~0.1 deg over +-50 mm
        tie_rod_inner:    [-0.150, 0.345, 0.150]   # rack end, rack centred
        tie_rod_outer:    [-0.130, 0.680, 0.160]   # steering-arm ball joint (knuckle)
        wheel_center:     [ 0.000, 0.750, 0.277]   # track 1.50 m; z = 0.3008 - 4340 N / 176.4 kN/m (static tire deflection)
        spring_lower:     [-0.0147, 0.6311, 0.450] # spring seat on the strut (on the L->T axis)
        spring_upper:     [-0.0338, 0.5643, 0.760] # spring upper seat at the top mount (chassis)
        damper_lower:     [-0.00546, 0.66338, 0.300]  # damper body at the knuckle (on the L->T axis)
        damper_upper:     [-0.035, 0.560, 0.780]   # damper rod at the top mount = strut_top
      travel_range: [-0.14, 0.14]   # x0 fit range, m (bump +); beyond both stops
      steer_range: [-0.70, 0.70]    # x1 fit range, rad (inner wheel at lock ~0.6 rad)
      static_toe: 0.001             # rad per wheel, toe-in + (0.06 deg)
      static_camber: -0.005         # rad, top of wheel inward (-0.29 deg)
      # wheel rate for 1.25 Hz ride with 400 kg sprung per corner, in series with the tire:
      # K_ride = (2 pi 1.25)^2 400 = 24.7 kN/m -> K_wheel = 28.7 kN/m; motion ratio
      # dl/dz = 0.967 (exact kinematics at design) -> rate = 28.7e3 / 0.967^2 = 30.7 kN/m.
      # free length = design length 0.31769 + static force (400.25*9.81/0.967 = 4060 N) / rate
      spring: {rate: 30700.0, free_length: 0.4499}   # N/m along its axis, m
      # linear equivalent c = 2 * 0.30 * sqrt(28.7e3 * 400) / 0.967^2 = 2174 N s/m at the damper;
      # bump 0.6 c, rebound 1.4 c up to 0.1 m/s, digressive above (knee at 0.1 m/s)
      damper:
        bump:    {velocities: [0, 0.05, 0.1, 0.3, 0.6, 1.0], forces: [0, 65, 130, 300, 500, 750]}      # m/s compression, N
        rebound: {velocities: [0, 0.05, 0.1, 0.3, 0.6, 1.0], forces: [0, 152, 304, 700, 1150, 1700]}  # m/s extension, N
      bump_stop: {clearance: 0.070, rate: 1.0e5, cubic_rate: 2.0e8}   # m of damper compression, N/m, N/m^3
      rebound_stop: {clearance: 0.080, rate: 1.5e5, cubic_rate: 1.0e8}                   # m of damper extension, N/m
      # roll stiffness from the bar = rate * track^2 = 12000 * 1.5^2 = 27 kN m/rad
      # (springs give 28.7e3 * 1.5^2 / 2 = 32 kN m/rad): front-biased roll stiffness
      antiroll_bar: {rate: 12000.0}   # N/m of wheel-centre travel difference L-R
    unsprung:
      mass: 42.0                # per corner: wheel+tire 19, brake 9, knuckle/strut 10, half arm+driveshaft 4, kg
      inertia: {ixx: 1.2, iyy: 1.4, izz: 1.2}   # carrier+wheel non-spin part about the wheel centre, kg m^2
    wheel:
      spin_inertia: 1.1         # 14" wheel+tire 0.9 + disc 0.05 + driveshaft/diff share, kg m^2
    tire: &tire_205_60R14       # THEORY.md UA-tire sample 205/60R14
      unloaded_radius: 0.3008   # m
      width: 0.205              # m
      vertical_stiffness: 176400.0    # N/m
      vertical_damping: 500.0         # N s/m (light carcass damping)
      # slip stiffnesses and their load dependence: the Magic Formula 5.2 sample car tire
      # 205/60R15 (Pacejka, Tire and Vehicle Dynamics, 2nd ed. 2006, App. 3; MSC Adams
      # MF_205_60R15.tir): FNOMIN 4000 N, PKX1 21.687, PKX2 13.728, PKX3 -0.4098, PKY1 -21.92,
      # PKY2 2.0012 (docs/CONFIG.md). K_s = 21.7 F_z at F_z0 (typical 15-25 F_z)
      nominal_load: 4000.0            # F_z0 = FNOMIN, N
      longitudinal_stiffness: 86748.0 # CSLIP at F_z0 = PKX1 * FNOMIN, N
      longitudinal_stiffness_load_variation: 0.6330   # PKX2 / PKX1, -
      longitudinal_stiffness_load_exponent: -0.4098   # PKX3, -
      cornering_stiffness: 70119.0    # CALPHA at F_z0 = |PKY1| FNOMIN sin(2 atan(1/PKY2)), N/rad
      cornering_stiffness_peak_load: 2.0012            # PKY2: K_a peaks at 2.0 F_z0, -
      camber_stiffness: 8094.0        # CGAMMA, N/rad
      rolling_resistance: 0.01        # C_rr, -
      friction_static: 1.0            # U0
      friction_sliding: 0.8           # U1
      relaxation_length_longitudinal: 0.10   # m
      relaxation_length_lateral: 0.30        # m (about one tire radius)
      carcass_damping_time: 0.010      # tau_c = c/k of the carcass, s: a numerical choice above the physical ~0.5 ms (docs/CONFIG.md)
      sliding_limit_time: 0.006        # t_q, s (docs/CONFIG.md)
  rear:
    steered: false
    suspension:
      type: trailing_arm        # semi-trailing arm, independent, unsteered
      hardpoints:               # LEFT side, design frame, m
        # arm pivot axis swept 7 deg in plan view (outer bush ahead): mild semi-trailing arm,
        # camber and toe change with travel come from the sweep (see numbers below)
        pivot_inner:  [-2.300, 0.200, 0.290]
        pivot_outer:  [-2.250, 0.600, 0.290]
        wheel_center: [-2.700, 0.750, 0.285]   # z = 0.3008 - 2774 N / 176.4 kN/m
        spring_lower: [-2.620, 0.560, 0.240]   # coil seat on the arm
        spring_upper: [-2.620, 0.560, 0.540]   # body
        damper_lower: [-2.750, 0.640, 0.210]   # damper eye on the arm, behind the axle line
        damper_upper: [-2.800, 0.620, 0.600]   # body
      travel_range: [-0.14, 0.14]   # m
      static_toe: 0.002             # rad toe-in per wheel
      static_camber: -0.010         # rad
      # 1.45 Hz with 244.86 kg sprung per corner: K_ride 20.3 kN/m -> K_wheel 23.0 kN/m;
      # spring dl/dz = 0.779 (exact kinematics) -> rate 23.0e3 / 0.779^2 = 37.9 kN/m;
      # free length = 0.30000 + (244.86*9.81/0.779 = 3085 N) / 37900.
      # Kinematics: camber -0.75 deg at +50 mm bump, +0.76 at -50 mm; toe +0.04 deg both ways
      spring: {rate: 37900.0, free_length: 0.38140}   # N/m, m
      # c = 2 * 0.30 * sqrt(23.0e3 * 244.86) / 1.088^2 = 1203 N s/m at the damper
      damper:
        bump:    {velocities: [0, 0.05, 0.1, 0.3, 0.6, 1.0], forces: [0, 36, 72, 144, 253, 397]}
        rebound: {velocities: [0, 0.05, 0.1, 0.3, 0.6, 1.0], forces: [0, 84, 168, 337, 589, 926]}
      bump_stop: {clearance: 0.070, rate: 1.0e5, cubic_rate: 2.0e8}
      rebound_stop: {clearance: 0.080, rate: 1.5e5, cubic_rate: 1.0e8}
      antiroll_bar: {rate: 6000.0}  # N/m of wheel travel difference: 13.5 kN m/rad
    unsprung:
      mass: 38.0                # per corner: wheel+tire 19, drum brake 6, hub 4, ~2/3 of the arm 9, kg
      inertia: {ixx: 1.2, iyy: 1.4, izz: 1.2}   # kg m^2
    wheel:
      spin_inertia: 0.95        # wheel+tire+drum, kg m^2
    tire: *tire_205_60R14

steering:
  # rack gain d(mean road-wheel angle)/d(rack travel) = 7.69 rad/m at centre (exact kinematics,
  # steer_for_rack; rack +y steers the wheels RIGHT in this rear-steer layout) ->
  # pinion_radius = 1 / (16 * 7.69) = 0.00812 m/rad: 16:1 in kingpin rotation; measured as the
  # road-wheel heading in the ground plane the ratio is 16.4:1 (cos of the kingpin inclination)
  pinion_radius: 0.00812        # rack travel per pinion radian, m/rad
  pinion_inertia: 0.03          # pinion + column + steering wheel, kg m^2
  rack_mass: 2.5                # kg
  column_stiffness: 115.0       # torsion bar ~2 N m/deg, N m/rad
  column_damping: 1.5           # N m s/rad
  steering_wheel_lock: 7.5      # rad (~1.2 turns each way): mean road wheel ~0.47 rad

powertrain:
  drive: fwd                    # front-wheel drive
  differential: inboard              # on the chassis: the drive-shaft reaction acts on the chassis (anti-squat/lift)
  awd_front_share: 0.5          # unused (fwd)
  engine:                       # 2.0 L NA petrol, full-load curve
    speed:  [800, 1500, 2500, 3500, 4500, 5500, 6200, 6600]   # rpm
    torque: [110, 160, 182, 190, 186, 172, 150, 0]             # N m
    idle_speed: 800             # rpm
    drag_torque: 25.0           # engine braking at closed throttle, N m
  gear_ratios: [3.45, 1.94, 1.29, 0.97, 0.78]   # 5-speed manual
  final_drive: 4.06
  efficiency: 0.90
  shift_up_speed: 5800          # rpm
  shift_down_speed: 1800        # rpm

brakes:
  # 1 g stop: 1450*9.81*0.30 m = 4270 N m total, ~70/30 split -> 1500 / 640 N m; capacity a bit above
  max_torque_front: 1800.0      # per wheel at full pedal, N m
  max_torque_rear: 750.0        # per wheel at full pedal, N m
  stick_time: 0.008             # a held brake stops its wheel (relative to the carrier) in this time, s
