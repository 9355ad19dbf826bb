"""Linear spring-dashpot: F = k_n delta, tangential k_t; the materials' stiffnesses in series."""

import math

from warpdem.constants import PAIR_STIFFNESS_NORMAL, PAIR_STIFFNESS_TANGENTIAL


def _series(ka: float, kb: float) -> float:
    return 2.0 * ka * kb / (ka + kb)


class Linear:
    name = "linear"
    material_fields = (("normal_stiffness", "N/m"),)
    damping_factor = 2.0  # pair damping = factor x zeta
    elastic_energy_share = 0.5
    servo_stiffness_factor = 1.0
    rayleigh_time = False
    restitution_time_span = 3.0 * math.pi

    @staticmethod
    def restitution_force(x: float, v: float, c: float) -> float:
        return x + c * v

    @staticmethod
    def pair_stiffness(a, b, kn_override):
        """(k_n, k_t) of materials a and b [N/m] (k_n: a pair override if given), or None."""
        if a.normal_stiffness is None or b.normal_stiffness is None:
            return None
        kn = kn_override or _series(a.normal_stiffness, b.normal_stiffness)
        ratio = _series(a.stiffness_ratio * a.normal_stiffness, b.stiffness_ratio * b.normal_stiffness) / _series(
            a.normal_stiffness, b.normal_stiffness
        )
        return kn, ratio * kn

    @staticmethod
    def stiffness_at(row, r_eff: float, delta: float):
        return row[PAIR_STIFFNESS_NORMAL], row[PAIR_STIFFNESS_TANGENTIAL]

    @staticmethod
    def impact_speed_for(row, m_eff: float, r_eff: float, delta: float) -> float:
        return delta * math.sqrt(row[PAIR_STIFFNESS_NORMAL] / m_eff)

    @staticmethod
    def collision(stiffness: float, m_eff: float, r_eff: float, v: float):
        return math.pi * math.sqrt(m_eff / stiffness), v * math.sqrt(m_eff / stiffness)

    @staticmethod
    def overlap_under(force: float, stiffness: float, r_eff: float) -> float:
        return force / stiffness


LAW = Linear()
