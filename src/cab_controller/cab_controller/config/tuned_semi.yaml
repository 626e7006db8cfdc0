# cabrig_tune study tune_tuned_semi, trial 5: lowest training delta_av_pct_mean among the feasible Pareto trials: peak actuator force <= force_limit_n, peak end-stop force <= passive's (training runs), the constraint cases' metrics <= passive's
# run it: scripts/rig.sh --controller tuned_semi --params-file tuned_semi_tuned.yaml ...
tuned_semi:
  ros__parameters:
    preset: tuned_semi
    q_acc: 4.636574722798314
    q_vel: 1.0
    q_stroke: 1.0
    r_force: 1.0
    chassis_hz: 2.0
    w_cab: 1.0
    w_chassis: 3.0
    sigma_stroke: 0.0007
    sigma_vel: 0.005
    latency_steps: 2.0
    f_fric: 107.0427794134902
    v_fric: 0.01
    rough_q_acc: 0.5
    rough_q_vel: 1.0
    rough_q_stroke: 1.0
    rough_r_force: 1.0
    rough_chassis_hz: 2.0
    rough_w_cab: 1.0
    rough_w_chassis: 3.0
    rough_sigma_stroke: 0.0007
    rough_sigma_vel: 0.005
    rough_latency_steps: 2.0
    rough_f_fric: 80.0
    rough_v_fric: 0.01
    rho_lo: 0.06
    rho_hi: 0.09
    rho_tau: 2.0
    roll_c: 8060.064833975789
    roll_on: 0.009905074454243941
    roll_band: 0.03
    roll_hz: 1.0
    s_on: 0.025
    s_full: 0.038
    c_firm: 12000.0
    k_barrier: 0.0
    tau_valve: 0.01
