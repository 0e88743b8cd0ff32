"""Vertical tyre forces per wheel (Figure 1, third module): axle loads from the pitch plane, then
the left/right split from the roll plane (Rezaeian et al. 2015, as used by Rawash et al. 2018).

Axle loads, moment balance of the whole car about each contact line, with the sprung body's pitch
acceleration from the pitch observer (the quasi-static formula alone misses the pitch overshoot):
    F_zf = [m (b a_z - h a_x) - I_y theta''] / L,   F_zr = [m (a a_z + h a_x) + I_y theta''] / L
a_z is the measured vertical specific force (it carries heave), a_x the road-frame acceleration.

Lateral transfer per axle j (positive onto the right wheel in a left turn, a_y > 0):
    dF_j = [ M_j  +  h_rc,j m_s a_y s_j  +  2 m_u a_y r_w ] / t_j
    M_j  = K_j phi + C_j phi'      (elastic: the axle's share of the body roll moment)
    s_j  = the axle's share of the sprung lateral force (b_s / L front, a_s / L rear)
The second term is the geometric transfer through the roll centre, the third the unsprung masses'
own inertia at wheel-centre height. Every term scales with the estimated mass, which is why the
forces are poor until the mass has converged (paper, section 3.1).
"""
from __future__ import annotations

import math

import numpy as np

from ..config import VehicleConfig

_NAN4 = (math.nan,) * 4


class VerticalForceEstimator:
    """Stateless: each call maps the current accelerations, angles and mass to four loads."""

    def __init__(self, vehicle: VehicleConfig) -> None:
        v = vehicle
        self.v = v
        self.length = v.wheelbase
        kf, kr = v.roll_stiffness()
        tf = 0.5 * v.tyre_vertical_stiffness * v.track_front**2
        tr = 0.5 * v.tyre_vertical_stiffness * v.track_rear**2
        self.k_roll = (kf * tf / (kf + tf), kr * tr / (kr + tr))   # series with the tyres, N m/rad
        self.c_roll = v.roll_damping()
        a_s = v.sprung_cg_to_front_axle
        self.share = ((self.length - a_s) / self.length, a_s / self.length)
        self.wheel_centre = v.wheel_radius_loaded

    def static_loads(self, mass: float) -> tuple[float, float, float, float]:
        """The four loads of the car of ``mass`` kg at rest on a level road, N (FL FR RL RR)."""
        v = self.v
        front = v.cg_to_rear_axle * mass * 9.81 / (2 * v.wheelbase)
        rear = v.cg_to_front_axle * mass * 9.81 / (2 * v.wheelbase)
        return (front, front, rear, rear)

    def step(self, *, mass: float, ax_road: float, ay_road: float, az: float, roll: float,
             roll_rate: float, pitch_accel: float) -> np.ndarray:
        """Loads (4,) N, FL FR RL RR. Accelerations m/s^2 (az: measured specific force), angles rad.
        All four NaN when an input is not finite."""
        return np.array(self.step_values(mass=mass, ax_road=ax_road, ay_road=ay_road, az=az,
                                         roll=roll, roll_rate=roll_rate, pitch_accel=pitch_accel))

    def step_values(self, *, mass: float, ax_road: float, ay_road: float, az: float, roll: float,
                    roll_rate: float, pitch_accel: float) -> tuple[float, float, float, float]:
        """`step` as a tuple of four floats, N (the strategy's path: no array). Written out per
        axle (the same operations in the same order as a loop over the axles)."""
        v = self.v
        length = self.length
        m_s = mass - 4.0 * v.unsprung_mass
        pitch_moment = v.pitch_inertia * pitch_accel
        fz_front = (mass * (v.cg_to_rear_axle * az - v.cg_height * ax_road) - pitch_moment) / length
        fz_rear = (mass * (v.cg_to_front_axle * az + v.cg_height * ax_road) + pitch_moment) / length
        unsprung = 2.0 * v.unsprung_mass * ay_road * self.wheel_centre
        (k_f, k_r), (c_f, c_r), (s_f, s_r) = self.k_roll, self.c_roll, self.share
        elastic = k_f * roll + c_f * roll_rate
        geometric = v.roll_centre_height_front * m_s * ay_road * s_f
        transfer = (elastic + geometric + unsprung) / v.track_front
        fl = max(0.5 * fz_front - transfer, 0.0)
        fr = max(0.5 * fz_front + transfer, 0.0)
        elastic = k_r * roll + c_r * roll_rate
        geometric = v.roll_centre_height_rear * m_s * ay_road * s_r
        transfer = (elastic + geometric + unsprung) / v.track_rear
        rl = max(0.5 * fz_rear - transfer, 0.0)
        rr = max(0.5 * fz_rear + transfer, 0.0)
        isfinite = math.isfinite
        if not (isfinite(fl) and isfinite(fr) and isfinite(rl) and isfinite(rr)):
            return _NAN4                    # max(nan, 0.0) is nan: NaN inputs land here
        return fl, fr, rl, rr
