"""Rigid-body consistency of the truck's sensor kinematics (cab_plant.kinematics, core).

Independent answers: a cab locked to the frame reads the frame's rigid-body accelerations
carried over the lever arm from the geometry; every IMU's acceleration is the second
derivative of its position (positions from the independent assembly's exactly rotated points,
differentiated numerically along the model's own trajectory).
"""

import numpy as np
import pytest
from plant_reference import Reference, jacobian
from scipy.spatial.transform import Rotation

from cab_plant.truck import RoadInput, TruckModel
from cabrig_common.vehicle import load_vehicle

G = 9.80665
V70 = 70 / 3.6
CAB_IMUS = ("b_pillar", "floor_front_right", "cab_cog")


def drive(m, n, steer_amp=0.03):
    """n steps of smooth post motion (0.7-3.1 Hz, each post its own phase) and a steering sine;
    the states (n + 1, 33) and IMU frames."""
    t = np.arange(n + 1) * m.dt
    f = np.array([0.7, 1.3, 2.1, 3.1])
    z = 0.004 * np.sin(2 * np.pi * f * t[:, None] + np.arange(4))
    zd = 0.004 * 2 * np.pi * f * np.cos(2 * np.pi * f * t[:, None] + np.arange(4))
    steer = steer_amp * np.sin(2 * np.pi * 0.9 * t)
    states, frames = [m.state], [m.sensors()]
    for k in range(n):
        m.step(np.zeros(4), RoadInput(z[k], zd[k], steer[k]),
               RoadInput(z[k + 1], zd[k + 1], steer[k + 1]))
        states.append(m.state)
        frames.append(m.sensors())
    return np.array(states), frames


def acceleration(imu) -> np.ndarray:
    """The point acceleration in the heading frame from an IMU sample: R f - g e_z with R the
    tilt (roll, pitch) of its orientation (REP-145 specific force)."""
    yaw, pitch, roll = Rotation.from_quat(imu.orientation).as_euler("ZYX")
    tilt = Rotation.from_euler("ZYX", [0.0, pitch, roll])
    return tilt.apply(imu.linear_acceleration) - [0.0, 0.0, G]


def d2(x, dt):
    return (x[2:] - 2 * x[1:-1] + x[:-2]) / dt**2


def test_locked_cab_reads_the_frames_rigid_body_accelerations():
    """Very stiff mounts and a rigid frame: at each cab IMU, the frame's acceleration at that
    point, a_x = (Z - h_p) theta_dd - Y r_dot, a_y = v_y_dot + v r + X r_dot - (Z - h_ra) phi_dd,
    a_z = z_dd + Y phi_dd - X theta_dd (X from the sprung CoG, Z above ground: the lever arms of
    the cab's geometry; h_p the pitch centre), tilted like the frame. This is the case the old
    model got wrong (a_x = -0.17 theta_dd instead of +(Z - h_p) theta_dd)."""
    v = load_vehicle()
    stiff = {"cab.k_f": 5e8, "cab.k_r": 5e8, "cab.k_x_front": 5e8, "cab.k_y_front": 5e8,
             "cab.k_y_rear": 5e8, "cab.k_arb": 5e9, "frame.f_bend": 300.0,
             "frame.f_tors": 300.0}
    v.update(stiff)
    m = TruckModel(v, "passive_linear")
    p = m.params
    states, frames = drive(m, 1600)
    dt = m.dt
    w = states[:, 15:32]
    wd = (w[2:] - w[:-2]) / (2 * dt)                 # dw/dt, central differences
    zs, phs, ths, vy, r = (wd[:, i] for i in (3, 4, 5, 15, 16))
    h_ra = p.h_cg - p.h_s
    cab_z = p.cab["z_mount"] + p.cab["h_c"]
    checked = 0
    for name in CAB_IMUS:
        px, py, pz = p.sensor_pos[name]
        X, Y, Z = p.x_c + px, py, cab_z + pz
        want = np.column_stack([(Z - p.h_pitch) * ths - Y * r,
                                vy + V70 * w[1:-1, 16] + X * r - (Z - h_ra) * phs,
                                zs + Y * phs - X * ths])
        got = np.array([acceleration(f.imu[name]) for f in frames[1:-1]])
        sl = slice(400, None)                          # after the start transient
        for axis in range(3):
            scale = np.sqrt(np.mean(want[sl, axis] ** 2))
            assert scale > 1e-3, (name, axis)
            err = np.sqrt(np.mean((got[sl, axis] - want[sl, axis]) ** 2))
            assert err < 0.01 * scale, (name, axis, err, scale)
            checked += 1
    assert checked == 9
    # the longitudinal lever of the B-pillar is its height above the pitch centre
    assert cab_z + p.sensor_pos["b_pillar"][2] - p.h_pitch == pytest.approx(2.0)


@pytest.mark.parametrize("configuration", ["rig", "driving"])
def test_every_imu_reads_the_second_derivative_of_its_position(configuration):
    """Along the model's own trajectory (the full flexible model, cab on its mounts), each IMU's
    acceleration equals the numerical second derivative of its position, the positions from
    the independent assembly's exactly rotated points (plant_reference), the truck's lateral
    position integrated from v_y + v psi and its heading psi."""
    v = load_vehicle()
    m = TruckModel(v, "passive_linear", configuration=configuration)
    from cab_plant.params import configure

    ref = Reference(configure(v, configuration), np.zeros(4), V70)
    p = m.params
    states, frames = drive(m, 2000)
    dt = m.dt
    q, vy, psi = states[:, :15], states[:, 30], states[:, 32]
    y_ref = np.concatenate([[0.0], np.cumsum(0.5 * dt * ((vy + V70 * psi)[1:]
                                                          + (vy + V70 * psi)[:-1]))])
    points = {name: (lambda qq, pc=p.sensor_pos[name]: ref.cab_point(qq, pc)) for name in CAB_IMUS}
    points["chassis_cog"] = lambda qq: ref.frame_point(qq, np.array([0.0, 0.0, p.h_cg])
                                                       + p.sensor_pos["chassis_cog"])
    points["front_axle"] = lambda qq: ref.axle_point(qq, 6, p.sensor_pos["front_axle"][1])
    rest = {name: (p.x_c + p.sensor_pos[name][0], p.sensor_pos[name][1]) for name in CAB_IMUS}
    rest["chassis_cog"] = tuple(p.sensor_pos["chassis_cog"][:2])
    rest["front_axle"] = (p.a + p.sensor_pos["front_axle"][0], p.sensor_pos["front_axle"][1])
    for name, fn in points.items():
        J = jacobian(fn, 15)                      # small motion: positions linear in q
        X, Y = rest[name]
        pos = q @ J.T
        pos[:, 0] += -Y * psi
        pos[:, 1] += y_ref + X * psi
        want = d2(pos, dt)
        got = np.array([acceleration(f.imu[name]) for f in frames[1:-1]])
        axes = (2,) if name == "front_axle" else (0, 1, 2)   # the axle model has no pitch
        for axis in axes:
            sl = slice(400, None)
            scale = np.sqrt(np.mean(want[sl, axis] ** 2))
            err = np.sqrt(np.mean((got[sl, axis] - want[sl, axis]) ** 2))
            assert err < 0.01 * scale + 1e-6, (name, axis, err, scale)
