"""The tuned presets (docs/controllers.md#beyond-the-thesis): family, semi-active, gains,
source, layers; the LQG gains not given are presets.LQG_DEFAULTS. Gains from
bench/tune_beyond.py on the training seeds."""

TUNED = {
    "tuned_semi": ("lqg", True, {
        "q_acc": 1.0, "q_vel": 1.0, "q_stroke": 1.0, "r_force": 1.0, "chassis_hz": 2.0,
        "w_cab": 1.0, "w_chassis": 3.0, "sigma_stroke": 7e-4, "sigma_vel": 5e-3,
        "latency_steps": 2.0, "f_fric": 80.0, "s_on": 0.025, "s_full": 0.038, "c_firm": 12000.0,
        "k_barrier": 0.0, "tau_valve": 0.01},
        "tuned for the realistic semi_active hardware and sensors", ("stroke", "valve_lag")),
    "tuned_active": ("lqg", False, {
        "q_acc": 1.0, "q_vel": 1.0, "q_stroke": 1.0, "r_force": 1.0, "chassis_hz": 2.0,
        "w_cab": 1.0, "w_chassis": 3.0, "sigma_stroke": 7e-4, "sigma_vel": 5e-3,
        "latency_steps": 2.0, "f_limit": 3500.0, "f_fric": 100.0, "s_on": 0.025, "s_full": 0.038,
        "c_firm": 8000.0, "k_barrier": 2e6},
        "tuned for the realistic active hardware and sensors", ("stroke",)),
}
