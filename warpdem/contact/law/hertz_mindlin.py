"""Hertz normal force, Mindlin no-slip tangential stiffness, Tsuji-type damping.

F = 4/3 E* sqrt(R*) delta^1.5, k_n = dF/d delta = 2 E* sqrt(R* delta), k_t = 8 G* sqrt(R* delta);
the pair table holds E* and G* (docs/physics.md)."""

import math

from warpdem.constants import PAIR_STIFFNESS_NORMAL, PAIR_STIFFNESS_TANGENTIAL


class HertzMindlin:
    name = "hertz_mindlin"
    material_fields = (("young", "Pa"), ("poisson", "-"))  # what a material must give for this law
    damping_factor = 2.0 * math.sqrt(5.0 / 6.0)  # pair damping = factor x |beta| (contact_params.damping_ratio)
    elastic_energy_share = 0.4  # elastic energy of a contact = share x F delta
    servo_stiffness_factor = 1.5  # dF/d delta = factor x F / delta (the servos' gains)
    rayleigh_time = True  # the materials' Rayleigh time is a reference step (contact.timestep.rayleigh_time_step)
    # the dimensionless collision of safety.effective_restitution: time span and the force law
    restitution_time_span = 10.0

    @staticmethod
    def restitution_force(x: float, v: float, c: float) -> float:
        return x**1.5 + c * math.sqrt(1.5 * math.sqrt(max(x, 0.0))) * v

    @staticmethod
    def pair_stiffness(a, b, kn_override):
        """(E*, G*) of materials a and b [Pa], or None where one of them lacks the data."""
        if None in (a.young, a.poisson, b.young, b.poisson):
            return None  # an unused pair with incomplete data; Scene.validate guards the used ones
        e_star = 1.0 / ((1 - a.poisson**2) / a.young + (1 - b.poisson**2) / b.young)
        g_star = 1.0 / (2 * (2 - a.poisson) * (1 + a.poisson) / a.young + 2 * (2 - b.poisson) * (1 + b.poisson) / b.young)
        return e_star, g_star

    @staticmethod
    def stiffness_at(row, r_eff: float, delta: float):
        """(k_n, k_t) [N/m] of a contact of the pair-table ``row`` at overlap ``delta`` [m]."""
        root = math.sqrt(r_eff * delta)
        return 2.0 * row[PAIR_STIFFNESS_NORMAL] * root, 8.0 * row[PAIR_STIFFNESS_TANGENTIAL] * root

    @staticmethod
    def impact_speed_for(row, m_eff: float, r_eff: float, delta: float) -> float:
        """The approach speed whose undamped collision overlaps by ``delta`` [m/s]."""
        return math.sqrt(16.0 * row[PAIR_STIFFNESS_NORMAL] * math.sqrt(r_eff) * delta**2.5 / (15.0 * m_eff))

    @staticmethod
    def collision(stiffness: float, m_eff: float, r_eff: float, v: float):
        """(duration [s], largest overlap [m]) of an undamped collision at approach speed v > 0."""
        e_star = stiffness
        overlap = (15.0 * m_eff * v * v / (16.0 * e_star * math.sqrt(r_eff))) ** 0.4
        duration = 2.868 * (m_eff * m_eff / (r_eff * e_star * e_star * v)) ** 0.2
        return duration, overlap

    @staticmethod
    def overlap_under(force: float, stiffness: float, r_eff: float) -> float:
        """The overlap [m] at which the elastic force is ``force`` [N] (stiffness E*)."""
        return (3.0 * force / (4.0 * stiffness * math.sqrt(r_eff))) ** (2.0 / 3.0)


LAW = HertzMindlin()
