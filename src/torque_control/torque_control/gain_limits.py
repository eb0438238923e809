"""Upper bounds on kp, kv for a stable loop sampled at period T (Jury's conditions at each
joint's smallest effective inertia, docs/math.md section 12)."""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from .bounds import sample_joint_space
from .errors import GainError
from .gains import AccelerationPDGains

SAMPLES = 500  # configurations of the joint range (fixed seed)


@dataclass(frozen=True)
class GainLimits:
    period: float            # T [s]
    inertia_min: np.ndarray  # (n,) m per joint [kg m^2 or kg]

    @classmethod
    def from_model(cls, model, period: float, samples: int = SAMPLES,
                   seed: int = 0) -> "GainLimits":
        qs, _ = sample_joint_space(model, samples, seed)
        inv_diag = np.max([np.diag(np.linalg.inv(model.mass_matrix(q))) for q in qs], axis=0)
        return cls(float(period), 1.0 / inv_diag)

    def effective(self, law_class, gains, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(kp', kv') per joint of the law's error dynamics (docs/math.md section 12)."""
        kp, kv = gains.vector("kp", n), gains.vector("kv", n)
        if isinstance(gains, AccelerationPDGains):
            return kp, kv
        m = self.inertia_min
        if _uses_slotine_li(law_class):
            return kp / m, kp / kv + kv / m
        return kp / m, kv / m

    def check(self, law: str, law_class, gains, n: int) -> None:
        """Raise GainError naming the first joint whose loop would be unstable."""
        if not all(hasattr(gains, name) for name in ("kp", "kv")):
            return
        T = self.period
        kp, kv = self.effective(law_class, gains, n)
        where = ("acceleration level" if isinstance(gains, AccelerationPDGains) else
                 "at the smallest inertia {:.4g}")
        broken = [("kv' T < 2", kv * T >= 2.0), ("kp' T < 2 kv'", kp * T >= 2.0 * kv),
                  ("kp' T^2 + 2 kv' T < 4", kp * T * T + 2.0 * kv * T >= 4.0)]
        for condition, bad in broken:
            if np.any(bad):
                j = int(np.argmax(bad))
                raise GainError(
                    f"{law}.kp/kv: joint {j + 1} would make the loop at T = {T:g} s unstable "
                    f"(kp {gains.vector('kp', n)[j]:.4g}, kv {gains.vector('kv', n)[j]:.4g}; "
                    f"error dynamics kp' = {kp[j]:.4g} 1/s^2, kv' = {kv[j]:.4g} 1/s, "
                    f"{where.format(self.inertia_min[j])}; stable needs {condition})")


def _uses_slotine_li(law_class) -> bool:
    # The passivity laws build their feedback from `_slotine_li.SlotineLi`; finding it in the
    # law's module keeps this free of a list of law names.
    from .laws._slotine_li import SlotineLi

    return any(value is SlotineLi for value in vars(sys.modules[law_class.__module__]).values())
