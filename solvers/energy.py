"""Energy of a rotary-wing UAV: the power model of Zeng, Xu & Zhang, "Energy minimization for wireless
communication with rotary-wing UAV", IEEE Trans. Wireless Commun. 18(4), 2019, eq. (12):

    P(V) = P0 (1 + 3 V^2 / U_tip^2) + Pi (sqrt(1 + V^4 / (4 v0^4)) - V^2 / (2 v0^2))^(1/2)
           + 1/2 d0 rho s A V^3,

with the blade profile power P0 = delta/8 rho s A Omega^3 R^3, the induced power in hover
Pi = (1 + k) W^(3/2) / sqrt(2 rho A), the tip speed U_tip = Omega R and the mean induced velocity in hover
v0 = sqrt(W / (2 rho A)). Their default airframe (Table I) is the default here: P0 = 79.86 W, Pi = 88.63 W,
v0 = 4.03 m/s, P(0) = 168.48 W (hover), P(20 m/s) = 178.3 W.

A UAV flying distance L at speed V and hovering for h seconds spends P(V) L / V + P(0) h joules. On a
static mission (no hovering) a battery of E Wh is therefore exactly a distance limit E 3600 V / P(V).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class Airframe:
    """Zeng et al.'s symbols, SI units; defaults: their Table I."""

    delta: float = 0.012  # profile drag coefficient
    rho: float = 1.225  # air density, kg/m^3
    s: float = 0.05  # rotor solidity
    A: float = 0.503  # rotor disc area, m^2
    omega: float = 300.0  # blade angular velocity, rad/s
    R: float = 0.4  # rotor radius, m
    k: float = 0.1  # incremental correction factor to induced power
    W: float = 20.0  # aircraft weight, N
    d0: float = 0.6  # fuselage drag ratio

    @property
    def blade_power(self) -> float:  # P0, W
        return self.delta / 8 * self.rho * self.s * self.A * self.omega**3 * self.R**3

    @property
    def induced_power(self) -> float:  # Pi, W
        return (1 + self.k) * self.W**1.5 / math.sqrt(2 * self.rho * self.A)

    @property
    def tip_speed(self) -> float:  # U_tip, m/s
        return self.omega * self.R

    @property
    def induced_velocity(self) -> float:  # v0, m/s
        return math.sqrt(self.W / (2 * self.rho * self.A))

    def power(self, v: float) -> float:
        """P(V) in watts at forward speed v m/s (eq. 12 of Zeng et al.); P(0) is the hover power."""
        p0, pi, u, v0 = self.blade_power, self.induced_power, self.tip_speed, self.induced_velocity
        a = v**2 / (2 * v0**2)
        induced = math.sqrt(1 / (math.hypot(1, a) + a))  # = (sqrt(1 + a^2) - a)^(1/2), without cancellation
        return p0 * (1 + 3 * v**2 / u**2) + pi * induced + 0.5 * self.d0 * self.rho * self.s * self.A * v**3

    def energy(self, distance: float, hover: float, v: float) -> float:
        """Joules for flying `distance` m at v m/s and hovering `hover` s."""
        return self.power(v) * distance / v + self.power(0.0) * hover

    def range(self, battery_wh: float, v: float) -> float:
        """The distance a full battery of `battery_wh` flies at v m/s without hovering, m."""
        return battery_wh * 3600.0 * v / self.power(v)

    def as_dict(self) -> dict:
        return asdict(self)
