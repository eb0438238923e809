"""The adaptive laws' gains and their design (docs/math.md sections 3 and 6)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .. import bounds
from ..friction import SMOOTHING_VELOCITY
from ..gains import Gains, gain_field

MIN_PARAMETER_RANGE = 0.1  # adaptive box: each body's parameters within +-10 % at least
PAYLOAD_RADIUS_FACTOR = 2.0  # adaptive box: payload centre within 2 x the stated distance
ADAPTATION_BANDWIDTH = 0.5  # adaptation frequency, times w (each law's `adaptation_rate`)
# Slotine-Li's: at 0.5 its slow modes had not converged in 10 s on the UR10 (final 0.075 rad
# against E0/10 = 0.051), the xArm7 (0.21 against 0.065) and the SO-101; at 2 they reach 0.011,
# 0.048 and 0.086 (docs/math.md section 6), every other arm no worse
SLOTINE_LI_ADAPTATION_BANDWIDTH = 2.0
PREDICTION_RATE = 100.0  # beta [1/s] of the prediction-error term (beta dt < 2)


def per_parameter(mass, first_moment, inertia) -> np.ndarray:
    """(10 per body,) from per-body values of the three kinds (m; m c; inertia entries)."""
    return np.concatenate([np.repeat([m, c, i], [1, 3, 6])
                           for m, c, i in zip(mass, first_moment, inertia)])


@dataclass(frozen=True)
class AdaptationGains(Gains):
    """Gamma diagonal per body and kind of parameter; Gamma^-1 = gamma S^2, S the box's half
    widths."""

    adaptation_bandwidth: ClassVar[float] = ADAPTATION_BANDWIDTH  # w_a / w of the design

    gamma_mass: float | tuple = gain_field(1.0, "Gamma entry of each body's mass; rate 1/Gamma")
    gamma_first_moment: float | tuple = gain_field(1.0, "Gamma entry of each body's m c")
    gamma_inertia: float | tuple = gain_field(1.0, "Gamma entry of each body's inertia entries")
    parameter_range: float = gain_field(0.1, "projection box: each body's parameters within"
                                        " [1 - f, 1 + f] times the nominal", upper=0.99,
                                        lower_inclusive=True, per_joint=False)
    payload_mass_max: float = gain_field(0.0, "projection box: payload at the flange up to"
                                         " this mass [kg]", lower_inclusive=True,
                                         per_joint=False)
    payload_radius: float = gain_field(0.0, "projection box: payload centre of mass within"
                                       " this distance of the last joint frame [m]",
                                       lower_inclusive=True, per_joint=False)
    prediction_rate: float = gain_field(0.0, "beta of the prediction-error term [1/s] (0: "
                                        "off)", lower_inclusive=True, per_joint=False,
                                        upper=1000.0)
    prediction_normalization: float = gain_field(
        1.0, "nu of the prediction-error term, in units of tr(Y Gamma^-1 Y^T)",
        per_joint=False)
    friction_rate_viscous: float | tuple = gain_field(
        0.0, "Gamma_f^-1 entry of each joint's viscous friction b (0: b^ stays at "
        "friction.viscous)", lower_inclusive=True)
    friction_rate_coulomb: float | tuple = gain_field(
        0.0, "Gamma_f^-1 entry of each joint's Coulomb friction f_c (0: f_c^ stays at "
        "friction.coulomb)", lower_inclusive=True)

    @classmethod
    def design_fields(cls, model, context) -> dict:
        """Box, per-body Gamma^-1 = gamma S^2 and the prediction-error term."""
        fields = super().design_fields(model, context)
        unc = context.uncertainty
        box = dict(parameter_range=max(MIN_PARAMETER_RANGE, unc.relative_range),
                   payload_mass_max=float(max(unc.payload_mass)),
                   payload_radius=PAYLOAD_RADIUS_FACTOR * float(np.linalg.norm(unc.payload_com)))
        lower, upper = bounds.parameter_box(model.pi, *box.values())
        half = 0.5 * (upper - lower).reshape(-1, bounds.PARAMETERS_PER_BODY)
        scale = {"gamma_mass": half[:, bounds.MASS].max(axis=1),
                 "gamma_first_moment": half[:, bounds.FIRST_MOMENT].max(axis=1),
                 "gamma_inertia": half[:, bounds.INERTIA_DIAG + bounds.INERTIA_OFF].max(axis=1)}
        floor = 1e-9 * max(float(s.max()) for s in scale.values())
        scale = {k: np.maximum(s, floor) for k, s in scale.items()}
        w_a = cls.adaptation_bandwidth * context.bandwidth
        gamma = cls.adaptation_rate(model, scale, context.samples, fields, w_a)
        fields.update(box)
        fields.update({k: tuple(float(x) for x in 1.0 / (gamma * s ** 2))
                       for k, s in scale.items()})
        # Friction adapts only where an error is stated, each joint's mode at w_a
        for kind, stated, column in zip(("viscous", "coulomb"), unc.friction_bounds(model.n),
                                        friction_columns(context.samples[1])):
            rates = cls.friction_rate(model, context.samples, fields, w_a, column)
            fields[f"friction_rate_{kind}"] = tuple(float(x) for x in
                                                    np.where(stated > 0.0, rates, 0.0))
        # Prediction-error term: nu = the mean of tr(Y Gamma^-1 Y^T) along the motion, so
        # the normalization halves the step at typical excitation and bounds it where large.
        K = mean_excitation(model, scale_vector(scale), context.samples)
        fields["prediction_normalization"] = float(gamma * np.trace(K))
        fields["prediction_rate"] = PREDICTION_RATE
        return fields

    @classmethod
    def friction_rate(cls, model, samples, pd_fields: dict, w_a: float,
                      column: np.ndarray) -> np.ndarray:
        """Gamma_f^-1 per joint: M_jj r_dot = -y_j theta~_j, theta~_dot = Gamma_f^-1 y_j r_j has
        its mode at w_a for Gamma_f^-1 = w_a^2 m_ref / E[y^2] (`column`: y along the motion,
        (K, n); docs/math.md section 17)."""
        return per_mean_square(w_a ** 2 * bounds.reference_inertia(model), column)

    @classmethod
    def adaptation_rate(cls, model, scale: dict, samples, pd_fields: dict, w_a: float) -> float:
        """gamma of Gamma^-1 = gamma S^2: the fastest mode at w_a [rad/s] (docs/math.md section
        6)."""
        K = mean_excitation(model, scale_vector(scale), samples)
        m = bounds.reference_inertia(model)
        lam = np.linalg.eigvalsh(K / np.sqrt(np.outer(m, m)))[-1]
        return float(w_a ** 2 / lam)


def mean_excitation(model, S, samples, through_mass: bool = False,
                    count: int = 50) -> np.ndarray:
    """Mean of (Y S)(Y S)^T over `count` points of the motion (with `through_mass`: M^-1 Y S)."""
    q, v, a = samples
    idx = np.linspace(0, len(q) - 1, count).astype(int)
    K = np.zeros((model.n, model.n))
    for k in idx:
        YS = model.regressor(q[k], v[k], a[k]) * S
        if through_mass:
            YS = np.linalg.solve(model.mass_matrix(q[k]), YS)
        K += YS @ YS.T
    return K / len(idx)


def scale_vector(scale: dict) -> np.ndarray:
    """S (10 per body,) from the per-body half widths {"gamma_mass": .., ...}."""
    return per_parameter(scale["gamma_mass"], scale["gamma_first_moment"],
                         scale["gamma_inertia"])


def friction_columns(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The friction regressor's columns along the motion: v and tanh(v / v_s), (K, n) each."""
    return v, np.tanh(v / SMOOTHING_VELOCITY)


def per_mean_square(numerator: np.ndarray, column: np.ndarray) -> np.ndarray:
    """numerator / E[y^2] per joint; 0 where the joint does not move."""
    mean_square = np.mean(column ** 2, axis=0)
    return np.where(mean_square > 0.0, numerator / np.where(mean_square > 0.0, mean_square, 1.0),
                    0.0)
