"""Materials along the drill's path: the cutting law of each, with its source.

Each material's torque and thrust are given for the whole lip of a reference bit engaged (full
engagement) at a reference speed and feed rate, with power-law exponents for the feed per
revolution, the spindle speed and the diameter (after Jacobs 1976 and Sui & Sugita 2019: thrust
and torque rise with feed and diameter and fall with speed). A bit of diameter D turning at n
(rpm) and advancing at v (mm/s), whole lip engaged, sees

    T = T_ref (f / f_ref)^a (n / n_ref)^(b_T + a) (D / D_ref)^2,   f = 60 v / n (mm/rev)
    F = F_ref (f / f_ref)^a (n / n_ref)^(b_F + a) (D / D_ref)

so that at the reference feed rate, T falls with speed as n^b_T (the measured trend at a fixed
feed rate, where the feed per revolution falls as 1/n). Torque grows as D^2 and thrust as D,
as a lip's chip load integrated over its radius gives (mechanistic drilling models). The
feed exponent a = 0.8 is our fit of a 335 % rise of thrust from 0.5 to 3 mm/s in bovine
cortex (Arch Bone Jt Surg), taken for every material (an assumption).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

FEED_EXPONENT = 0.8


@dataclass(frozen=True)
class Material:
    """A material's cutting law: whole-lip torque (N*mm) and thrust (N) at the reference bit,
    speed and feed rate, and how they change with speed at that feed rate."""

    torque_nmm: float
    thrust_n: float
    diameter_mm: float = 3.2
    speed_rpm: float = 1000.0
    feed_mm_s: float = 2.0
    torque_speed_exponent: float = -0.7
    thrust_speed_exponent: float = -0.3
    feed_exponent: float = FEED_EXPONENT
    kind: str = "cortical"
    """cortical, cancellous or soft: what a transition into it is, and whether a bit that no
    longer turns stalls on it (bone) or passes (soft tissue)."""
    source: str = ""
    assumed: str = ""

    def at(self, diameter_mm: float, speed_rpm: float, feed_mm_s: float) -> tuple[float, float]:
        """Whole-lip torque (N*m) and thrust (N) for a bit of that diameter, speed and feed."""
        f_ratio = (feed_mm_s / speed_rpm) / (self.feed_mm_s / self.speed_rpm)
        n_ratio = speed_rpm / self.speed_rpm
        d_ratio = diameter_mm / self.diameter_mm
        a = self.feed_exponent
        torque = self.torque_nmm * f_ratio**a * n_ratio ** (self.torque_speed_exponent + a)
        thrust = self.thrust_n * f_ratio**a * n_ratio ** (self.thrust_speed_exponent + a)
        return 1e-3 * torque * d_ratio**2, thrust * d_ratio


def _exponent(y0: float, y1: float, x0: float, x1: float) -> float:
    return math.log(y1 / y0) / math.log(x1 / x0)


# MacAvelia et al. 2012, J Biomech Eng: 3.2 mm bit, 2 mm/s, 1000 / 1250 / 1500 rpm
_HUMAN = dict(torque_nmm=186.0, thrust_n=198.0,
              torque_speed_exponent=_exponent(186, 140, 1000, 1500),
              thrust_speed_exponent=_exponent(198, 176, 1000, 1500))  # fmt: skip
_SAWBONES = dict(torque_nmm=67.0, thrust_n=87.0,
                 torque_speed_exponent=_exponent(67, 53, 1000, 1500),
                 thrust_speed_exponent=_exponent(87, 76, 1000, 1500))  # fmt: skip
# Orelaja et al. 2020, J Healthc Eng 8817422: 2.5 mm bit, robot feed, 1000 -> 1500 rpm
_BOVINE = dict(torque_nmm=41.2, thrust_n=20.1, diameter_mm=2.5,
               torque_speed_exponent=_exponent(41.2, 24.2, 1000, 1500),
               thrust_speed_exponent=_exponent(20.1, 12.3, 1000, 1500))  # fmt: skip
_PORCINE = dict(torque_nmm=37.0, thrust_n=11.3, diameter_mm=2.5,
                torque_speed_exponent=_exponent(37.0, 22.0, 1000, 1500),
                thrust_speed_exponent=_exponent(11.3, 8.1, 1000, 1500))  # fmt: skip
CANCELLOUS_FRACTION = 0.05

MATERIALS: dict[str, Material] = {
    "human-cortical": Material(
        **_HUMAN,
        source="MacAvelia et al. 2012, J Biomech Eng: human femoral cortex, 3.2 mm bit, "
        "2 mm/s; 186 / 158 / 140 N*mm and 198 / 181 / 176 N at 1000 / 1250 / 1500 rpm",
    ),
    "human-cancellous": Material(
        **{
            **_HUMAN,
            "torque_nmm": CANCELLOUS_FRACTION * 186.0,
            "thrust_n": CANCELLOUS_FRACTION * 198.0,
        },  # fmt: skip
        kind="cancellous",
        source="Tsai (compiled in Orelaja et al. 2020, table 6): cancellous 1-1.5 N against "
        "cortical up to 50 N in the trochanter",
        assumed="5 % of the human cortex's torque and thrust, with its speed trends; the "
        "medullary canal at midshaft (marrow, sparse trabeculae) is taken as this",
    ),
    "sheep-cortical": Material(
        **_HUMAN,
        source="none found for drilling",
        assumed="the human cortex's cutting law (ovine cortical bone has a density and "
        "strength close to human; an assumption, not a measurement)",
    ),
    "sheep-cancellous": Material(
        **{
            **_HUMAN,
            "torque_nmm": CANCELLOUS_FRACTION * 186.0,
            "thrust_n": CANCELLOUS_FRACTION * 198.0,
        },  # fmt: skip
        kind="cancellous",
        assumed="as human-cancellous",
    ),
    "bovine-cortical": Material(
        **_BOVINE,
        source="Orelaja et al. 2020, J Healthc Eng 8817422: 20.1 -> 12.3 N, 41.2 -> 24.2 N*mm, "
        "2.5 mm bit, 1000 -> 1500 rpm, robot feed",
        assumed="that study's feed rate taken as 2 mm/s",
    ),
    "porcine-cortical": Material(
        **_PORCINE,
        source="Orelaja et al. 2020: 11.3 -> 8.1 N, 37 -> 22 N*mm, 2.5 mm bit, 1000 -> 1500 rpm",
        assumed="that study's feed rate taken as 2 mm/s",
    ),
    "sawbones-cortical": Material(
        **_SAWBONES,
        source="MacAvelia et al. 2012: Sawbones femur, 87-76 N and 67-53 N*mm at "
        "1000-1500 rpm, 3.2 mm bit, 2 mm/s",
    ),
    "sawbones-foam": Material(
        **{**_SAWBONES, "torque_nmm": 0.1 * 67.0, "thrust_n": 0.1 * 87.0},
        kind="cancellous",
        assumed="the solid rigid polyurethane foam inside the shell: 10 % of the shell's "
        "torque and thrust",
    ),
    "soft-tissue": Material(
        torque_nmm=2.0,
        thrust_n=2.0,
        torque_speed_exponent=0.0,
        thrust_speed_exponent=0.0,
        kind="soft",
        assumed="muscle and fat ahead of and behind the bone: 2 N*mm and 2 N at 2 mm/s, about "
        "1 % of cortex (the bit wraps rather than cuts them)",
    ),
}
