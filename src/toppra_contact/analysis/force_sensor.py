r"""The force sensor a force loop reads: the engine's contact force, with noise and a filter's lag.

The true normal force :math:`f` is the engine's: the rigid engine's
:math:`|D| \lambda`, MuJoCo's contact force. The sensor adds a constant ``bias``
(N: a sensor not zeroed, or drifted with temperature) and white noise,
sampled at ``rate`` (Hz) and held between samples, :math:`\sigma \xi_j` with
:math:`\xi_j` standard normal from a seeded generator (a run is repeatable), and
filters the sum by a first-order low-pass of time constant ``lag`` (s),

.. math:: \dot f_m = (f + b + \sigma \xi_{\lfloor t\, \mathrm{rate} \rfloor} - f_m) / T_f,

or reads it at once with ``lag = 0``. Defaults: no bias, no noise and no lag, the
ideal sensor the closed forms of the force loop are stated for (docs/verification.md);
``verify --force-noise N --force-lag S`` sets the last two, for single runs and
``--robustness`` alike.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..exceptions import SolverError

#: Hz, the rate at which the noise is drawn: a controller's 1 kHz.
NOISE_RATE = 1000.0


@dataclass(frozen=True)
class ForceSensor:
    """Noise (N, standard deviation), the low-pass filter's time constant (s), bias (N), the noise's rate (Hz) and seed."""

    noise: float = 0.0
    lag: float = 0.0
    bias: float = 0.0
    rate: float = NOISE_RATE
    seed: int = 0
    _draws: dict = field(default_factory=dict, init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        for key in ("noise", "lag"):
            value = getattr(self, key)
            if not (np.isfinite(value) and value >= 0.0):
                raise SolverError(f"force sensor {key} must be a finite number >= 0, got {value}")
        if not np.isfinite(self.bias):
            raise SolverError(f"force sensor bias must be a finite force in N, got {self.bias}")
        if not (np.isfinite(self.rate) and self.rate > 0.0):
            raise SolverError(f"force sensor noise rate must be a positive frequency in Hz, got {self.rate}")

    def describe(self) -> dict:
        return {"noise": self.noise, "lag": self.lag, "bias": self.bias, "noise_rate": self.rate, "seed": self.seed}

    def noise_at(self, t: float) -> float:
        """b + sigma xi_j at time t (s), j = floor(t rate): the same value for the same t, in any order of asking."""
        if self.noise == 0.0:
            return self.bias
        j = int(np.floor(max(t, 0.0) * self.rate))
        block = j // 4096
        draws = self._draws.get(block)
        if draws is None:
            draws = np.random.default_rng([self.seed, block]).standard_normal(4096)
            self._draws[block] = draws
        return float(self.bias + self.noise * draws[j % 4096])
