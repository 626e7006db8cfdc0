# cabrig vehicle description: a loaded 4x2 tractor (fifth-wheel ballast) on a four-post rig.
# Two configurations: `rig` (the chassis keys below: the four-post rig with the ballast on the
# fifth wheel; every comfort and long-dip run) and `driving` (the `driving:` overrides: the
# semitrailer's fifth-wheel share rolling with the tractor; the lane changes).
# ROS 2 parameters file shared by every node (`--params-file`). SI units; REP-103 axes
# (x forward, y left, z up), positions relative to the named origin.
# Sources: [S1]...[S25] as in docs/vehicle.md (from the project's vehicle-parameter research).
# Confidence: H = from a source, M = several sources agree on the range, L = estimate.
/**:
  ros__parameters:
    cab:
      m_c: 1250.0        # kg, cab mass on the cab suspension; [S1] MAN cab cabinMass 1242.6 (H)
      J_xx: 1490.0       # kg m^2, cab roll inertia about its CoG; [S1] cabinJxx (H)
      J_yy: 1273.0       # kg m^2, cab pitch inertia about its CoG; [S1] cabinJyy (H)
      J_zz: 1476.0       # kg m^2, cab yaw inertia about its CoG; [S1] cabinJzz (H)
      h_c: 1.05          # m, cab CoG above the plane of the upper mounts; [S1] (H)
      l_f: 0.83          # m, CoG to the front mounts along x (mounts ahead of the CoG); [S1] (H)
      l_r: 0.97          # m, CoG to the rear mounts along x (behind the CoG); [S1] (H)
      w_f: 0.655         # m, half track of the front cab mounts; [S1] (H)
      w_r: 0.56          # m, half track of the rear cab mounts; [S1] (H)
      k_f: 25000.0       # N/m, front corner air spring, linearised; [S1] LUT springFront (M)
      k_r: 20000.0       # N/m, rear corner air spring, linearised; [S1] LUT springRear (M)
      c_f: 3000.0        # N s/m, front passive damper, linear equivalent; [S1] LUT damperFront (M)
      c_r: 2500.0        # N s/m, rear passive damper, linear equivalent; [S1] LUT damperRear (M)
      k_arb: 45000.0     # N m/rad, front cab stabiliser on the cab roll relative to the frame at the
                         #   front mounts; [S1] cRollBarLin 35 kN/m at y = +-0.576 m: 4 k y^2 = 46e3 (M).
                         #   The thesis's Adams plant has it (sec 2.1.1); its design model leaves it out (sec 2.4)
      # Front cab bushings (the front suspension "absorbs forces in the vertical, lateral and
      # longitudinal direction", thesis sec 2.1.1) and the rear lateral links and dampers, per side.
      k_x_front: 500000.0  # N/m, front bushing, longitudinal; rubber bushing rate, no source found (L)
      c_x_front: 1500.0    # N s/m, front bushing, longitudinal (rubber, ~ 0.1 of critical) (L)
      k_y_front: 250000.0  # N/m, front bushing, lateral; no source found (L)
      c_y_front: 1000.0    # N s/m, front bushing, lateral (L)
      k_y_rear: 25000.0    # N/m, rear lateral link (swing arm); [S1] cSwingArm 25e3 (M, concept model)
      c_y_rear: 3000.0     # N s/m, rear lateral damper (thesis sec 2.1.1); none found, ~ the vertical
                           #   damper's linear rate (L)
      c_res_front: 300.0   # N s/m, residual vertical damping in parallel with the front damper hardware
                           #   (bushing hysteresis, seals), with every hardware kind (L)
      c_res_rear: 200.0    # N s/m, residual vertical damping at the rear (air spring, seals) (L)
      z_mount: 1.05      # m, cab mount plane above ground at static equilibrium; ref sec 2 z_cm (L)
      x_mount_front: 1.33  # m, front cab mounts ahead of the front axle; ref sec 2 x_cm,f [S1] (M)
      stop_clearance: 0.040  # m, free stroke from the design position to the bump and rebound stops;
                             #   [S1] LUT knee at +-35..40 mm (H)
      k_stop: 500000.0   # N/m, end-stop stiffness at contact; [S1] LUT slopes 0.4-1.2 MN/m (M)
      stop_progression: 0.010  # m, progressive stop: F = k_stop d (1 + d/stop_progression), d the
                               #   penetration; [S1] bumpLength 0.01 m (M)
      c_stop: 800.0      # N s/m, end-stop damping while in contact; none found (L)
    # Passive cab damper curve (hardware `passive`), per corner. v = relative velocity upper - lower,
    # m/s (+ = extension); f = damper force on the cab, N (+ pushes the cab up, so f < 0 in
    # extension). Monotonic, asymmetric (rebound firmer than bump at speed), degressive; slope at
    # v = 0 equals cab.c_f / cab.c_r. Shape after [S1] LUT damperFront/damperRear (M); scaled to
    # the linear equivalents above. Outside the table the end slopes continue (linear extrapolation).
    passive_damper:
      v_front: [-1.0, -0.5, -0.3, -0.1, -0.05, 0.0, 0.05, 0.15, 0.3, 0.5, 1.0]
      f_front: [1100.0, 800.0, 600.0, 300.0, 150.0, 0.0, -150.0, -450.0, -675.0, -975.0, -1475.0]
      v_rear: [-1.0, -0.5, -0.3, -0.1, -0.05, 0.0, 0.05, 0.15, 0.3, 0.5, 1.0]
      f_rear: [917.0, 667.0, 500.0, 250.0, 125.0, 0.0, -125.0, -375.0, -562.5, -812.5, -1229.0]
      # Low-speed characteristic: seal and guide friction of the damper, -f_friction tanh(v /
      # v_friction) added to the curve (passive hardware; the realistic semi-active and active
      # hardware have their own below). Typical truck dampers: 50-150 N breakaway (L, no source).
      f_friction_front: 80.0  # N
      f_friction_rear: 80.0   # N
      v_friction: 0.005       # m/s, velocity over which the friction builds up (regularisation) (L)
    # Cab suspension hardware (per corner). See docs/cab_plant.md for the models.
    hardware:
      semi_active:
        c_min: 300.0        # N s/m, fully open valve; typical CDC 5-10 % of c_max (L)
        c_max: 12000.0      # N s/m, fully closed valve; ~4x the passive linear equivalent (L)
        tau_valve: 0.010    # s, first-order valve time constant (CDC valves 5-20 ms) (M)
        f_friction: 80.0    # N, seal friction, as the passive damper's (L)
        c_failsafe_front: 6000.0  # N s/m, de-energised valve = firm fixed damping, front (L)
        c_failsafe_rear: 5000.0   # N s/m, de-energised valve, rear (L)
      semi_active_ideal:
        c_failsafe_front: 3000.0  # N s/m, fail-safe linear damping, front (= cab.c_f) (L)
        c_failsafe_rear: 2500.0   # N s/m, fail-safe linear damping, rear (= cab.c_r) (L)
      active:
        f_max: 4000.0       # N, actuator force limit per corner (+-): ~1.2x the static corner load, below
                            #   the ideal actuators' peaks of the thesis (Table 5.2: 3.9-4.8 kN) (L)
        bandwidth: 15.0     # Hz, first-order actuator bandwidth (L)
        c_parallel: 500.0   # N s/m, the actuator's own viscous damping in parallel (L)
        f_friction: 100.0   # N, actuator seal friction (L)
      # semi_active_ideal / active_ideal: the thesis's ideal dampers and actuators (sec 6.1): no
      # limit, no lag, no friction (active_ideal's fail-safe: the passive curve).
    chassis:             # the rig configuration (ballast block on the fifth wheel)
      m_s: 17000.0       # kg, sprung mass incl. cab and fifth-wheel load; ref sec 2 build-up (M)
      I_xx: 11400.0      # kg m^2, sprung roll inertia about its CoG, ballast block 2.4 x 2.0 x 1.0 m;
                         #   ref sec 2 I_xx,s (L-M)
      I_yy: 40900.0      # kg m^2, sprung pitch inertia about its CoG; ref sec 2 (L-M)
      I_zz: 46800.0      # kg m^2, yaw inertia (tractor + fifth-wheel share) about the sprung CoG; ref sec 3 (L-M)
      a: 2.24            # m, front axle ahead of the sprung CoG; ref sec 2 (M)
      b: 1.46            # m, drive axle behind the sprung CoG; ref sec 2 (M)
      h_cg: 1.16         # m, sprung CoG above ground, ballast at 1.15 m; ref sec 2 h_s,rig (M)
      h_s: 0.24          # m, sprung CoG above the roll axis: roll centres 0.80 / 1.00 m (ref sec 3)
                         #   give 0.92 m under the sprung CoG (M)
      h_pitch: 0.55      # m, the frame's pitch centre above ground (the frame point with no fore-aft
                         #   motion): the tyres hold the axles fore-aft on the posts (or the road),
                         #   the springs hold the frame at about wheel-centre height (315/80R22.5
                         #   loaded radius ~0.5 m); no source for the linkage (L)
    frame:               # the flexible frame (thesis sec 3.1: the comfort value rises with it)
      front: 1.45        # m, frame front end ahead of the front axle (the cab's front mounts sit 1.33 m
                         #   ahead of it) (L)
      length: 6.0        # m, frame length; ref sec 2 L_frame (L)
      f_bend: 8.0        # Hz, first vertical bending (beaming), free-free; ref sec 2 f_b1, range 6-10 (L)
      zeta_bend: 0.03    # -, its damping ratio; ref sec 2 (L)
      m_bend: 1180.0     # kg, its modal mass for a unit displacement of the front end: frame and
                         #   components 4150 kg x 0.25 (uniform beam) + ballast 11600 kg x 0.11^2 at the
                         #   fifth wheel (xi = 0.75) (L, estimate)
      f_tors: 6.0        # Hz, first torsion, free-free; ref sec 2 f_t1, range 4-8 (L)
      zeta_tors: 0.03    # -, its damping ratio; ref sec 2 (L)
      J_tors: 3200.0     # kg m^2, its modal inertia for a unit twist of the front end: ballast roll
                         #   inertia 5450 x cos^2(pi 0.75) + frame ~1000 x 0.5 (L, estimate)
    axle_front:
      m: 700.0           # kg, front unsprung mass (beam axle, hubs, brakes, 2 wheels); ref sec 2 [S4] (M)
      J_xx: 450.0        # kg m^2, axle roll inertia; ref sec 2 (L)
      k_s: 300000.0      # N/m, primary (leaf) spring rate per side; ref sec 2 (M)
      s: 0.50            # m, lateral half-spacing of the springs; ref sec 2 [S2] (M)
      c_s: 12000.0       # N s/m, primary damper per side, linear equivalent; ref sec 2 [S4] (M)
      d: 0.80            # m, lateral half-spacing of the dampers; ref sec 2 (L)
      k_arb: 350000.0    # N m/rad, anti-roll bar (roll K_phi,f 0.50 MN m/rad incl. springs); ref sec 2 [S6] (H)
      k_t: 900000.0      # N/m, vertical stiffness per tyre (one tyre per side); ref sec 2 [S4] (M)
      c_t: 1000.0        # N s/m, tyre damping per tyre; ref sec 2 (L)
      track: 2.05        # m, track (wheel centres), the posts fl/fr; ref sec 2 [S6] (M)
    axle_rear:
      m: 1100.0          # kg, drive-axle unsprung mass (axle, differential, 4 wheels); ref sec 2 [S4] (M)
      J_xx: 620.0        # kg m^2, axle roll inertia; ref sec 2 (L)
      k_s: 300000.0      # N/m, primary (air) spring rate per side; ref sec 2 (M)
      s: 0.55            # m, lateral half-spacing of the springs; ref sec 2 (M)
      c_s: 16000.0       # N s/m, primary damper per side; ref sec 2 [S4] (M)
      d: 0.75            # m, lateral half-spacing of the dampers; ref sec 2 (L)
      k_arb: 818000.0    # N m/rad, anti-roll bar (K_phi,r 1.00 MN m/rad incl. springs); ref sec 2 [S6] (H)
      k_t: 1800000.0     # N/m, per side: twin tyres of 0.9 MN/m on one post; ref sec 2 [S4] (M)
      c_t: 2000.0        # N s/m, per side (twin tyres); ref sec 2 (L)
      track: 1.84        # m, track of the twin-pair centres, the posts rl/rr; ref sec 2 [S2] (M)
    handling:
      steering_ratio: 20.0   # -, steering wheel to road wheel angle; ref sec 3 (M)
      C_f: 300000.0      # N/rad, front axle cornering stiffness incl. steering compliance; ref sec 3 [S5] (L-M)
      C_r: 615000.0      # N/rad, drive axle cornering stiffness; ref sec 3 [S5] (M)
    # Sensor positions (REP-103, m, relative to the CoG of the body they are fixed to).
    sensors:
      b_pillar: [0.10, 1.00, 0.45]           # cab: driver's left ear at the B-pillar; ref sec 1 r_B (L)
      floor_front_right: [0.60, -0.90, -0.85]  # cab: front floor, right side (L)
      cab_cog: [0.0, 0.0, 0.0]               # cab CoG
      chassis_cog: [0.0, 0.0, 0.0]           # chassis: sprung CoG
      front_axle: [0.0, 0.0, 0.0]            # front axle centre (moves with the front axle)
    # The driving configuration (lane changes): the semitrailer's fifth-wheel share rolls with the
    # tractor at the laden trailer's CoG height (ref sec 3); these replace the chassis keys.
    driving:
      chassis:
        I_xx: 19700.0    # kg m^2, I_x,RA 29300 - m_s h_s^2; ref sec 3 (L)
        h_cg: 1.67       # m, trailer share at 1.9 m; ref sec 3 h_cg,drive (L-M)
        h_s: 0.75        # m, CoG above the roll axis; ref sec 3 (L-M)
