"""The thesis's published results (Ekberg & Hansson 2015, Chapter 5), transcribed per preset.

Each row is one subcase of Tables 4.1-4.5 with its comfort change against the benchmark
(passive) truck and the maximum damper force of any actuator, on the badly and the less
maintained road. The numbers are the thesis's own (Adams/Car truck with FTire), used only to
put the rig's measurements next to them; nothing here is a result of this simulation.
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class ThesisRow:
    """One subcase of the thesis.

    change_pct: comfort value change against the benchmark, % (negative = better), per road.
    max_force_kn: maximum damping force of any actuator, kN, per road.
    """

    preset: str
    family: str  # label of the control system as in the thesis
    case: int  # thesis test case 1-5
    subcase: int
    comfort_table: str  # e.g. "5.1"
    force_table: str  # e.g. "5.2"
    change_pct: dict  # {"badly": -27.0, "less": -32.0}
    max_force_kn: dict  # {"badly": 2.9, "less": 0.70}


def _rows(family, case, comfort_table, force_table, entries):
    return [
        ThesisRow(preset, family, case, sub, comfort_table, force_table,
                  {"badly": cb, "less": cl}, {"badly": fb, "less": fl})
        for sub, (preset, cb, cl, fb, fl) in enumerate(entries, start=1)
    ]


# (preset, change badly %, change less %, max force badly kN, max force less kN)
_TABLE = [
    # Tables 4.1, 5.1, 5.2: active individual skyhook, c_sky in kNs/m.
    *_rows("active skyhook, individual", 1, "5.1", "5.2", [
        ("skyhook_active_c10", -22, -32, 2.3, 0.49),
        ("skyhook_active_c20", -27, -32, 2.9, 0.70),
        ("skyhook_active_c50", -27, -32, 3.9, 1.0),
        ("skyhook_active_c100", -23, -29, 4.8, 1.2),
    ]),
    # Tables 4.2, 5.3, 5.4: semi-active individual skyhook (with no-jerk).
    *_rows("semi-active skyhook, individual", 2, "5.3", "5.4", [
        ("skyhook_semi_c1", 0, -14, 0.4, 0.16),
        ("skyhook_semi_c5", -10, -21, 1.5, 0.36),
        ("skyhook_semi_c10", -5.0, -18, 1.6, 0.50),
        ("skyhook_semi_c20", 5.0, -11, 2.2, 0.63),
    ]),
    # Tables 4.3, 5.5, 5.6: active modal skyhook (c_heave kNs/m, c_roll/c_pitch kNms/rad).
    *_rows("active skyhook, modal", 3, "5.5", "5.6", [
        ("modal_active_h100_r50_p50", -27, -36, 3.2, 0.81),
        ("modal_active_h100_r100_p50", -25, -36, 3.6, 0.99),
        ("modal_active_h100_r50_p100", -28, -36, 3.3, 0.83),
    ]),
    # Tables 4.4, 5.7, 5.8: semi-active modal skyhook.
    *_rows("semi-active skyhook, modal", 4, "5.7", "5.8", [
        ("modal_semi_h10_r5_p5", -5.0, -18, 0.82, 0.23),
        ("modal_semi_h10_r10_p5", -10, -18, 0.88, 0.27),
        ("modal_semi_h10_r5_p10", -8.3, -18, 0.83, 0.26),
    ]),
    # Tables 4.5, 5.9, 5.10: active LQR, Q = n Q0, R = R0.
    *_rows("active LQR", 5, "5.9", "5.10", [
        ("lqr_q1", -18, -32, 1.8, 0.40),
        ("lqr_q10", -27, -32, 2.9, 0.82),
        ("lqr_q20", -27, -32, 3.2, 0.97),
    ]),
]

THESIS = {row.preset: row for row in _TABLE}
"""Thesis results by preset name (every controller preset except `passive`)."""

FAMILIES = tuple(dict.fromkeys(row.family for row in _TABLE))
"""The thesis's five control systems, in the order of its Chapter 5."""


def _best(family: str) -> str:
    """Best subcase of a control system (what Figure 6.1 compiles): the lowest comfort change on
    the badly maintained road, then on the less maintained one; on a tie the lower max force."""
    rows = [r for r in _TABLE if r.family == family]
    return min(rows, key=lambda r: (r.change_pct["badly"], r.change_pct["less"],
                                    r.max_force_kn["badly"])).preset


BEST_OF_FAMILY = {family: _best(family) for family in FAMILIES}

# Case 6 (Table 4.6): the long dip with two active and two semi-active skyhook subcases.
LONG_DIP_PRESETS = ("skyhook_active_c20", "skyhook_active_c50",
                    "skyhook_semi_c5", "skyhook_semi_c10")
# Handling (Sections 5.1.2-5.5.2): the subcases the thesis shows in its lane-change figures.
HANDLING_PRESETS = (
    "skyhook_active_c20", "skyhook_active_c50", "skyhook_active_c100",
    "skyhook_semi_c5", "skyhook_semi_c10", "skyhook_semi_c20",
    "modal_active_h100_r50_p50", "modal_active_h100_r100_p50", "modal_active_h100_r50_p100",
    "modal_semi_h10_r5_p5", "modal_semi_h10_r10_p5", "modal_semi_h10_r5_p10",
    "lqr_q10", "lqr_q20",
)
