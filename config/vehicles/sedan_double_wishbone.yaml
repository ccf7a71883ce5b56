# Mid-size RWD sedan: double wishbone front / 4-link solid axle rear.
# The car of SAE 953763 Fig. 3 (6 bodies, 17 coordinates, 15 DOF). The paper gives no numbers:
# every value is a plausible mid-size sedan value, source or derivation in the comment.
# Frames (docs/ARCHITECTURE.md): design frame x forward, y left, z up, origin on the ground
# midway between the front wheel centres, at design ride height; hardpoints LEFT side, metres.
# Targets: total mass 1480 kg, 53/47 static front/rear, wheelbase 2.70 m, track 1.50 m,
# ride frequency 1.30 Hz front / 1.45 Hz rear, damping ratio 0.30, steering ratio 16:1.
name: sedan_double_wishbone
description: "Mid-size RWD sedan, double wishbone front / 4-link solid axle rear (SAE 953763 Fig. 3 car)"

chassis:
  # sprung = 1480 - 2 x 45 (front unsprung) - 2 x 58 (rear unsprung, live axle with diff) = 1274 kg
  mass: 1274.0                  # sprung mass, kg
  # x: front sprung load 0.53*1480 - 90 = 694.4 kg -> x_cg = -2.70*(1 - 694.4/1274) = -1.228 m
  cg: [-1.228, 0.0, 0.56]       # sprung CG in design frame, m (0.53 m total CG height)
  inertia: {ixx: 490.0, iyy: 1900.0, izz: 2100.0, ixy: 0.0, ixz: 0.0, iyz: 0.0}  # about sprung CG, kg m^2 (radii of gyration 0.62/1.22/1.28 m)

imu:
  position: [-1.228, 0.0, 0.56] # IMU at the sprung CG, m

axles:
  front:
    steered: true
    suspension:
      type: double_wishbone
      hardpoints:               # LEFT side, design frame, m
        lower_arm_front:  [ 0.150, 0.330, 0.135]   # lower wishbone front bush
        lower_arm_rear:   [-0.200, 0.330, 0.140]   # lower wishbone rear bush
        lower_ball_joint: [ 0.000, 0.720, 0.115]   # L
        upper_arm_front:  [ 0.080, 0.450, 0.470]   # upper wishbone front bush (shorter arm: camber gain in bump)
        upper_arm_rear:   [-0.170, 0.450, 0.460]   # upper wishbone rear bush
        upper_ball_joint: [-0.015, 0.665, 0.490]   # U. Kingpin L->U: 8.3 deg inclination, 2.3 deg caster, scrub +13 mm
        # rack end, rack centred; placed (Nelder-Mead on the exact kinematics) for small bump
        # steer: toe change < 0.01 deg over +-50 mm; camber -1.6 deg at +50 mm bump, +0.9 at -50 mm
        tie_rod_inner:    [-0.140, 0.367, 0.181]
        tie_rod_outer:    [-0.130, 0.700, 0.170]   # steering arm (rack behind the axle)
        wheel_center:     [ 0.000, 0.750, 0.279]   # track 1.50 m; z = 0.3008 - 3847 N / 176.4 kN/m
        spring_lower:     [-0.020, 0.600, 0.135]   # coil-over lower eye ON THE LOWER ARM
        spring_upper:     [-0.035, 0.560, 0.620]   # coil-over top (body), through the upper arm
        damper_lower:     [-0.020, 0.600, 0.135]   # same coil-over
        damper_upper:     [-0.035, 0.560, 0.640]
      travel_range: [-0.135, 0.135] # m: the bump stop carries > 3 x the static load at the end (test_suspension_range); wider ranges cost surrogate accuracy for this linkage (fit test)
      steer_range: [-0.70, 0.70]
      static_toe: 0.001             # rad toe-in per wheel (+0.06 deg)
      static_camber: -0.008         # rad (-0.46 deg), top of wheel inward
      # 1.30 Hz with 347.28 kg sprung per corner, in series with the tire:
      # K_ride = 23.2 kN/m -> K_wheel = 26.7 kN/m; coil-over motion ratio dl/dz = 0.680 (exact
      # kinematics at design) -> rate = 26.7e3 / 0.680^2 = 57.7 kN/m;
      # free length = design length 0.48688 + (347.28*9.81/0.680 = 5011 N) / 57700
      spring: {rate: 57700.0, free_length: 0.57373}   # N/m along its axis, m
      # c = 2 * 0.30 * sqrt(26.7e3 * 347.28) / 0.680^2 = 3948 N s/m at the damper;
      # bump slope 0.6 c, rebound 1.4 c up to 0.1 m/s, half that slope above (digressive)
      damper:
        bump:    {velocities: [0, 0.05, 0.1, 0.3, 0.6, 1.0], forces: [0, 118, 237, 474, 829, 1303]}    # m/s compression, N
        rebound: {velocities: [0, 0.05, 0.1, 0.3, 0.6, 1.0], forces: [0, 276, 553, 1105, 1934, 3040]}  # m/s extension, N
      bump_stop: {clearance: 0.050, rate: 1.0e5, cubic_rate: 2.0e8}   # damper compression 50 mm = ~73 mm wheel travel
      rebound_stop: {clearance: 0.060, rate: 1.5e5, cubic_rate: 1.0e8}                  # m of damper extension, N/m
      antiroll_bar: {rate: 10000.0}   # N/m of wheel travel difference: 22.5 kN m/rad roll stiffness
    unsprung:
      mass: 45.0                # per corner: wheel+tire 19, brake 9, upright+hub 11, half the arms 6, kg
      inertia: {ixx: 1.2, iyy: 1.4, izz: 1.2}   # carrier+wheel non-spin part about the wheel centre, kg m^2
    wheel:
      spin_inertia: 0.95        # wheel + tire + disc (undriven), kg m^2
    tire: &tire_205_60R14       # THEORY.md UA-tire sample 205/60R14
      unloaded_radius: 0.3008   # m
      width: 0.205              # m
      vertical_stiffness: 176400.0    # N/m
      vertical_damping: 500.0         # N s/m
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
      relaxation_length_lateral: 0.30        # m
      carcass_damping_time: 0.010      # tau_c = c/k of the carcass, s: a numerical choice above the physical ~0.5 ms (docs/CONFIG.md)
      sliding_limit_time: 0.006        # t_q, s (docs/CONFIG.md)
  rear:
    steered: false
    suspension:
      type: solid_axle
      hardpoints:               # same 4-link axle as sedan_macpherson (roll steer -0.06 rad/rad: understeer)
        lower_link_chassis: [-2.200, 0.580, 0.170]
        lower_link_axle:    [-2.720, 0.580, 0.200]
        upper_link_chassis: [-2.320, 0.450, 0.340]   # slopes down forward: side-view instant centre ~1.5 m ahead of the axle at 0.11 m -> ~36 % anti-lift under braking
        upper_link_axle:    [-2.620, 0.220, 0.400]
        wheel_center:       [-2.700, 0.750, 0.282]   # z = 0.3008 - 3411 N / 176.4 kN/m
        spring_lower:       [-2.760, 0.550, 0.250]
        spring_upper:       [-2.760, 0.550, 0.550]
        damper_lower:       [-2.860, 0.620, 0.210]
        damper_upper:       [-2.920, 0.600, 0.600]
      travel_range: [-0.14, 0.14]
      roll_range: [-0.20, 0.20]     # rad, + = left wheel up: one wheel on its bump stop, the other on its rebound stop (test_suspension_range)
      static_toe: 0.0
      static_camber: 0.0
      # 1.45 Hz with 289.72 kg sprung per corner: K_ride 24.0 kN/m -> K_wheel 27.8 kN/m;
      # dl/d(bounce) = 0.993 -> rate 28.2 kN/m; free length = 0.30000 + (2863 N) / 28200
      spring: {rate: 28200.0, free_length: 0.40152}   # N/m, m
      # c = 2 * 0.30 * sqrt(27.8e3 * 289.72) / 0.960^2 = 1849 N s/m at the damper
      damper:
        bump:    {velocities: [0, 0.05, 0.1, 0.3, 0.6, 1.0], forces: [0, 56, 111, 222, 389, 611]}
        rebound: {velocities: [0, 0.05, 0.1, 0.3, 0.6, 1.0], forces: [0, 130, 259, 518, 907, 1425]}
      bump_stop: {clearance: 0.080, rate: 1.0e5, cubic_rate: 2.0e8}
      rebound_stop: {clearance: 0.090, rate: 1.5e5, cubic_rate: 1.0e8}
      antiroll_bar: {rate: 0.0}     # none
    unsprung:
      mass: 58.0                # per corner: half of a live axle with diff (~70 kg) + wheel, tire, brake, kg
      inertia: {ixx: 1.2, iyy: 1.4, izz: 1.2}   # kg m^2
    wheel:
      spin_inertia: 1.25        # wheel+tire+disc 1.0 + half-shaft/diff/propshaft reflected, kg m^2
    tire: *tire_205_60R14

steering:
  # rack gain d(mean road-wheel angle)/d(rack) = 7.97 rad/m at centre (steer_for_rack; rack +y
  # steers RIGHT) -> pinion_radius = 1 / (16 * 7.97) = 0.00784 m/rad for 16:1
  pinion_radius: 0.00784        # m/rad
  pinion_inertia: 0.03          # pinion + column + steering wheel, kg m^2
  rack_mass: 2.5                # kg
  column_stiffness: 115.0       # N m/rad
  column_damping: 1.5           # N m s/rad
  steering_wheel_lock: 7.5      # rad

powertrain:
  drive: rwd                    # rear-wheel drive through the live axle's open diff
  differential: outboard             # on the live axle: the drive-shaft reaction acts on the axle
  awd_front_share: 0.5          # unused (rwd)
  engine:                       # 2.5 L straight six, full-load curve
    speed:  [800, 1500, 2500, 3500, 4500, 5500, 6200, 6600]   # rpm
    torque: [140, 200, 230, 240, 235, 220, 190, 0]             # N m
    idle_speed: 800             # rpm
    drag_torque: 30.0           # N m
  gear_ratios: [4.23, 2.52, 1.66, 1.22, 1.00]   # 5-speed manual
  final_drive: 3.46
  efficiency: 0.90
  shift_up_speed: 5800          # rpm
  shift_down_speed: 1800        # rpm

brakes:
  # 1 g stop: 1480*9.81*0.30 = 4355 N m total, 62/38 split -> 1350 / 830 N m; capacity a bit above
  max_torque_front: 1700.0      # per wheel at full pedal, N m
  max_torque_rear: 900.0        # per wheel at full pedal, N m
  stick_time: 0.008             # a held brake stops its wheel (relative to the carrier) in this time, s
