# cabrig_tune study tune_tuned_active, trial 15: lowest training delta_av_pct_mean among the feasible Pareto trials: peak actuator force <= force_limit_n, peak end-stop force <= passive's (training runs), the constraint cases' metrics <= passive's
# run it: scripts/rig.sh --controller tuned_active --params-file tuned_active_tuned.yaml ...
tuned_active:
  ros__parameters:
    preset: tuned_active
    q_acc: 5.0
    q_vel: 0.3
    q_stroke: 1.0
    r_force: 1.0
    chassis_hz: 2.0
    w_cab: 1.0
    w_chassis: 3.0
    sigma_stroke: 0.0007
    sigma_vel: 0.005
    latency_steps: 2.0
    f_limit: 3500.0
    f_fric: 100.0
    v_fric: 0.01
    rough_q_acc: 1.2675130099658394
    rough_q_vel: 2.5421644691982803
    rough_q_stroke: 1.0
    rough_r_force: 1.0
    rough_chassis_hz: 2.0
    rough_w_cab: 1.0
    rough_w_chassis: 3.0
    rough_sigma_stroke: 0.0007
    rough_sigma_vel: 0.005
    rough_latency_steps: 2.0
    rough_f_limit: 3500.0
    rough_f_fric: 100.0
    rough_v_fric: 0.01
    rho_lo: 0.06
    rho_hi: 0.09
    rho_tau: 2.0
    roll_c: 15217.34712114152
    roll_on: 0.04972567659633436
    roll_band: 0.03
    roll_hz: 1.0
    s_on: 0.025
    s_full: 0.038
    c_firm: 8000.0
    k_barrier: 2000000.0
