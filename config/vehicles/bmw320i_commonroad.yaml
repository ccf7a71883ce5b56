# BMW 320i after CommonRoad's vehicle model parameter set 2 (parameters_vehicle2, M. Althoff,
# "CommonRoad: Vehicle Models", values from the US DOT vehicle-dynamics data of a BMW 320i;
# converted from slug/ft/lbf to SI here). Quoted values: masses, CG distances and heights,
# sprung inertias, spring and damping rates (at the wheel), tracks, tire vertical rate,
# wheel spin inertia, effective radius, brake split. Not in that set (so plausible values,
# derivation in the comment): hardpoints, stops, anti-roll bars, Gim tire slip parameters,
# powertrain. The real car has MacPherson struts in front and a multi-link rear; the rear is
# modelled as an (unsteered) double wishbone with a toe link.
# Frames: design frame x forward, y left, z up, origin on the ground midway between the front
# wheel centres, at design ride height; hardpoints LEFT side, metres.
name: bmw320i_commonroad
description: "BMW 320i (CommonRoad parameters_vehicle2): MacPherson front / double wishbone (multi-link) rear, RWD"

chassis:
  mass: 965.7                   # sprung mass m_s = 66.17221 slug, kg (total m = 1093.3 kg)
  # a = 3.793293 ft = 1.1562 m behind the front axle; h_s = 2.01355 ft = 0.6137 m above ground
  cg: [-1.1562, 0.0, 0.6137]    # sprung CG in design frame, m (b = 1.4227 m -> wheelbase 2.5789 m)
  # I_Phi_s, I_y_s, I_z = 152.871, 1154.888, 1321.416 slug ft^2; I_xz_s = 0
  inertia: {ixx: 207.27, iyy: 1565.8, izz: 1791.6, ixy: 0.0, ixz: 0.0, iyz: 0.0}   # kg m^2

imu:
  position: [-1.1562, 0.0, 0.6137]   # at the sprung CG, m

axles:
  front:
    steered: true
    suspension:
      type: macpherson
      # the sedan_macpherson strut geometry moved to track T_f = 4.55 ft = 1.3868 m and to the
      # wheel-centre height 0.344 - 2926 N / 158.2 kN/m = 0.3255 m (static front corner load)
      hardpoints:
        lower_arm_front:  [ 0.02000, 0.30340, 0.16850]
        lower_arm_rear:   [-0.30000, 0.32340, 0.17850]
        lower_ball_joint: [ 0.00500, 0.64340, 0.17850]
        strut_top:        [-0.03500, 0.50340, 0.82850]
        tie_rod_inner:    [-0.15000, 0.28840, 0.19850]
        tie_rod_outer:    [-0.13000, 0.62340, 0.20850]
        wheel_center:     [ 0.00000, 0.69340, 0.32550]
        spring_lower:     [-0.01470, 0.57450, 0.49850]
        spring_upper:     [-0.03380, 0.50770, 0.80850]
        damper_lower:     [-0.00546, 0.60678, 0.34850]
        damper_upper:     [-0.03500, 0.50340, 0.82850]
      travel_range: [-0.14, 0.14]   # m, bump +
      steer_range: [-0.70, 0.70]    # rad
      static_toe: 0.001             # rad toe-in per wheel
      static_camber: -0.005         # rad
      # K_sf = 1675 lbf/ft = 24445 N/m at the wheel; strut motion ratio 0.967 (exact kinematics)
      # -> coil rate 24445 / 0.967^2 = 26131 N/m (ride 1.42 Hz with the tire in series);
      # free length = 0.31769 + (266.37 kg * 9.81 / 0.967 = 2702 N) / 26131
      spring: {rate: 26131.0, free_length: 0.42108}   # N/m, m
      # K_sdf = 122.3966 lbf s/ft = 1786 N s/m at the wheel -> 1909 N s/m at the damper as the
      # low-speed mean; split bump 0.6 / rebound 1.4, half slope above 0.1 m/s (not in CommonRoad)
      damper:
        bump:    {velocities: [0, 0.05, 0.1, 0.3, 0.6, 1.0], forces: [0, 57, 115, 229, 401, 630]}
        rebound: {velocities: [0, 0.05, 0.1, 0.3, 0.6, 1.0], forces: [0, 134, 267, 535, 936, 1470]}
      bump_stop: {clearance: 0.070, rate: 1.0e5, cubic_rate: 2.0e8}   # m of damper compression, N/m, N/m^3
      rebound_stop: {clearance: 0.080, rate: 1.5e5, cubic_rate: 1.0e8}
      antiroll_bar: {rate: 9000.0}  # N/m of wheel travel difference (plausible; CommonRoad's K_tsf is a DOT-model correction)
    unsprung:
      mass: 31.9                # m_uf = 4.371153 slug = 63.8 kg PER AXLE (m_s + 2*63.8 = m) -> per corner, kg
      inertia: {ixx: 1.0, iyy: 1.7, izz: 1.0}   # carrier+wheel about the wheel centre (I_uf 30.7 kg m^2 is the DOT axle roll inertia), kg m^2
    wheel:
      spin_inertia: 1.7         # I_y_w, kg m^2 (CommonRoad: forum value for a 235/65 R17)
    tire: &tire
      unloaded_radius: 0.344    # R_w, effective rolling radius (ADAMS documentation), used as unloaded radius, m
      width: 0.235              # 235/65 R17 (the I_y_w source), m
      vertical_stiffness: 158242.0    # K_zt = 10842.89 lbf/ft, N/m
      vertical_damping: 500.0         # N s/m (not in CommonRoad)
      # CommonRoad's tire is a Pacejka set; Gim parameters derived from it where possible:
      longitudinal_stiffness: 65000.0 # p_kx1 = 22.3 (Kx/Fz) * ~2900 N static load, N
      cornering_stiffness: 73600.0    # THEORY.md 205/60R14 sample (no direct Pacejka equivalent), N/rad
      camber_stiffness: 8094.0        # THEORY.md sample, N/rad
      rolling_resistance: 0.01        # -
      friction_static: 1.05           # ~p_dy1 = 1.05 (p_dx1 = 1.17)
      friction_sliding: 0.85          # -
      relaxation_length_longitudinal: 0.10   # m
      relaxation_length_lateral: 0.30        # m
      carcass_damping_time: 0.010      # tau_c = c/k of the carcass, s: a numerical choice above the physical ~0.5 ms (docs/CONFIG.md)
      sliding_limit_time: 0.006        # t_q, s (docs/CONFIG.md)
  rear:
    steered: false
    suspension:
      type: double_wishbone
      # the sedan_double_wishbone front geometry moved to x = -2.5789 (wheelbase a + b), track
      # T_r = 4.475 ft = 1.3640 m and wheel-centre height 0.344 - 2437 N / 158.2 kN/m = 0.3286 m;
      # the steering tie rod becomes the fixed toe link (bump steer < 0.01 deg over +-50 mm,
      # camber -1.6 deg at +50 mm bump)
      hardpoints:
        lower_arm_front:  [-2.42890, 0.26200, 0.18460]
        lower_arm_rear:   [-2.77890, 0.26200, 0.18960]
        lower_ball_joint: [-2.57890, 0.65200, 0.16460]
        upper_arm_front:  [-2.49890, 0.38200, 0.51960]
        upper_arm_rear:   [-2.74890, 0.38200, 0.50960]
        upper_ball_joint: [-2.59390, 0.59700, 0.53960]
        tie_rod_inner:    [-2.71890, 0.29900, 0.23060]
        tie_rod_outer:    [-2.70890, 0.63200, 0.21960]
        wheel_center:     [-2.57890, 0.68200, 0.32860]
        spring_lower:     [-2.59890, 0.53200, 0.18460]
        spring_upper:     [-2.61390, 0.49200, 0.66960]
        damper_lower:     [-2.59890, 0.53200, 0.18460]
        damper_upper:     [-2.61390, 0.49200, 0.68960]
      travel_range: [-0.135, 0.135] # m: the bump stop carries > 3 x the static load at the end (test_suspension_range); wider ranges cost surrogate accuracy for this linkage (fit test)
      static_toe: 0.002             # rad toe-in per wheel
      static_camber: -0.015         # rad (-0.86 deg)
      # K_sr = 1345 lbf/ft = 19629 N/m at the wheel; coil-over motion ratio 0.680 -> 19629 / 0.680^2
      # = 42463 N/m (ride 1.43 Hz); free length = 0.48688 + (216.48 kg * 9.81 / 0.680 = 3124 N) / 42463
      spring: {rate: 42463.0, free_length: 0.56044}   # N/m, m
      # K_sdr = 112.9981 lbf s/ft = 1649 N s/m at the wheel -> 3565 N s/m at the damper (mean)
      damper:
        bump:    {velocities: [0, 0.05, 0.1, 0.3, 0.6, 1.0], forces: [0, 107, 214, 428, 749, 1176]}
        rebound: {velocities: [0, 0.05, 0.1, 0.3, 0.6, 1.0], forces: [0, 250, 499, 998, 1747, 2745]}
      bump_stop: {clearance: 0.050, rate: 1.0e5, cubic_rate: 2.0e8}
      rebound_stop: {clearance: 0.060, rate: 1.5e5, cubic_rate: 1.0e8}
      antiroll_bar: {rate: 4000.0}  # N/m of wheel travel difference (plausible)
    unsprung:
      mass: 31.9                # m_ur per axle / 2, kg
      inertia: {ixx: 1.0, iyy: 1.7, izz: 1.0}   # kg m^2
    wheel:
      spin_inertia: 1.9         # I_y_w 1.7 + half-shaft/diff/propshaft reflected, kg m^2
    tire: *tire

steering:
  # rack gain 7.69 rad/m at centre (same strut geometry as sedan_macpherson; rack +y steers
  # RIGHT) -> 1 / (16 * 7.69) = 0.00812 m/rad for 16:1 (CommonRoad has no steering ratio)
  pinion_radius: 0.00812        # m/rad
  pinion_inertia: 0.03          # kg m^2
  rack_mass: 2.5                # kg
  column_stiffness: 115.0       # N m/rad
  column_damping: 1.5           # N m s/rad
  steering_wheel_lock: 7.5      # rad

powertrain:
  drive: rwd                    # T_se = 0: all engine torque to the rear
  differential: inboard              # on the chassis: the drive-shaft reaction acts on the chassis (anti-squat/lift)
  awd_front_share: 0.5          # unused
  engine:                       # 2.0 L straight six (plausible; not in CommonRoad)
    speed:  [800, 1500, 2500, 3500, 4500, 5500, 6200, 6600]   # rpm
    torque: [130, 165, 185, 190, 188, 175, 155, 0]             # N m
    idle_speed: 750             # rpm
    drag_torque: 25.0           # N m
  gear_ratios: [4.23, 2.52, 1.66, 1.22, 1.00]
  final_drive: 3.38
  efficiency: 0.90
  shift_up_speed: 5800          # rpm
  shift_down_speed: 1800        # rpm

brakes:
  # T_sb = 0.66 front share; a_max 11.5 m/s^2 * 1093.3 kg * 0.344 m = 4325 N m total
  # -> 0.66 / 2 = 1427 N m front, 0.34 / 2 = 735 N m rear per wheel; capacity a bit above
  max_torque_front: 1500.0      # per wheel at full pedal, N m
  max_torque_rear: 780.0        # per wheel at full pedal, N m
  stick_time: 0.008             # a held brake stops its wheel (relative to the carrier) in this time, s
