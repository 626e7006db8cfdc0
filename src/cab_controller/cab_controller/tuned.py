"""The tuned presets (docs/controllers.md#tuning): family, semi-active, gains, source, layers;
the LQG gains not given are presets.LQG_DEFAULTS.

bench/tune_beyond.py --grid on the training seed 101 (10 s, realistic hardware and sensors):
the smooth-road set from `--road less`, the rough-road set (`rough_*`) from `--road badly`;
the adaptive layer blends them by the roughness estimated from the chassis motion (the
thresholds between the training seed's 0.047 m/s on less and 0.104 m/s on badly).
"""

SCHEDULE = {"rho_lo": 0.06, "rho_hi": 0.09, "rho_tau": 2.0}
ROLL = {"roll_c": 20e3, "roll_on": 0.03, "roll_band": 0.03, "roll_hz": 1.0}

TUNED = {
    "tuned_semi": ("lqg", True, {
        "q_acc": 5.0, "q_vel": 1.0, "rough_q_acc": 0.5, "rough_q_vel": 1.0, **SCHEDULE,
        "f_fric": 80.0, "s_on": 0.025, "s_full": 0.038, "c_firm": 12000.0, "k_barrier": 0.0,
        "tau_valve": 0.01, **ROLL},
        "tuned for the realistic semi_active hardware and sensors (bench/tune_beyond.py)",
        ("adaptive", "roll", "stroke", "valve_lag")),
    "tuned_active": ("lqg", False, {
        "q_acc": 5.0, "q_vel": 0.3, "rough_q_acc": 0.5, "rough_q_vel": 1.0, **SCHEDULE,
        "f_limit": 3500.0, "f_fric": 100.0, "s_on": 0.025, "s_full": 0.038, "c_firm": 8000.0,
        "k_barrier": 2e6, **ROLL},
        "tuned for the realistic active hardware and sensors (bench/tune_beyond.py)",
        ("adaptive", "roll", "stroke")),
}
