"""A hand-written force servo: the paper's premise (the force tells when to stop) without learning.

It reads what every method reads -- ``z`` and the sensed force -- and nothing it learned:

1. **approach**: tilt (with a smooth start) to a little short of where a cylinder of the
   cup's rim and height would bring the content's estimated volume
   (``(f_init - f_empty) / (g rho)``) to the lip;
2. **seek**: tilt slowly until the force has fallen clearly below its value at rest
   (flow has started; the threshold is far above the sensor's noise and the inertial dip
   of a steady tilt);
3. **pour**: hold the rate of weight loss (low-passed force, differentiated) near the
   amount to pour over ``pour_seconds``, tilting on while it is slower and back while it
   is faster;
4. **return** when the weight still to lose, ``f - f_final``, falls to what will still
   leave while the cup is brought back (the measured rate times ``lead_s``), and stop
   once back at ``theta_1``.

The constants are physical guesses (a person's pace), fixed for every split; ``fit``
learns nothing.  It exists to show whether a lab's force carries the information a
pouring method needs: see the README's comparison against the open-loop baselines.
"""

from __future__ import annotations

import numpy as np

from ..sim import G_SI, N_PER_LBF, cup_table
from ._validation import Interval
from ._base import Contexts, TrajectoryGenerator

_APPROACH, _SEEK, _POUR, _RETURN = 0, 1, 2, 3


class ForceServo(TrajectoryGenerator):
    """Closed-loop force controller (no learning).

    Parameters
    ----------
    approach_speed, seek_speed, return_speed : float
        deg/s of the three motions.
    approach_margin : float
        deg short of the estimated onset where the approach ends.
    pour_seconds : float
        The pour is paced to lose the target weight in about this long.
    lead_s : float
        Seconds of the current outflow that will still leave after the return starts.
    smooth_s : float
        Time constant of the force's low-pass filter.
    max_pour_s : float
        The return starts at the latest this long after flow was detected.
    """

    name = "force-servo"
    # fixed physical guesses, not learned; nothing to tune on purpose (docs/design.md 5.1)
    _tags = {"force_feedback": True, "learned": False}
    _parameter_constraints = {k: [Interval(float, 0, 1000, "neither")] for k in (
        "approach_speed", "seek_speed", "return_speed", "pour_seconds", "lead_s", "smooth_s", "max_pour_s")}
    _parameter_constraints["approach_margin"] = [Interval(float, 0, 90)]

    def __init__(self, approach_speed: float = 80.0, seek_speed: float = 25.0, return_speed: float = 70.0,
                 approach_margin: float = 12.0, pour_seconds: float = 2.5, lead_s: float = 0.25,
                 smooth_s: float = 0.1, max_pour_s: float = 10.0):
        self.approach_speed = approach_speed
        self.seek_speed = seek_speed
        self.return_speed = return_speed
        self.approach_margin = approach_margin
        self.pour_seconds = pour_seconds
        self.lead_s = lead_s
        self.smooth_s = smooth_s
        self.max_pour_s = max_pour_s

    def fit(self, train, seed: int = 0) -> ForceServo:
        self.dt_ = float(train.dt)
        return self

    @staticmethod
    def _onset_estimate(z) -> np.ndarray:
        """Tilt (deg) at which the content reaches the lip of a cylinder of the cup's rim and height."""
        out = np.empty(len(z))
        for i, (f_init, f_empty, _, d_cup, h_cup, _, _, rho) in enumerate(z):
            volume_mm3 = max(f_init - f_empty, 0.0) * N_PER_LBF / G_SI / max(rho, 1e-6) * 1e6
            table = cup_table(round(d_cup / 2, 3), round(d_cup / 2, 3), round(h_cup, 3))
            out[i] = table.critical_angle(min(volume_mm3, 0.999 * table.cup.volume))
        return out

    def reset(self, contexts: Contexts) -> None:
        z = contexts.z
        n = contexts.n
        self._dt = contexts.dt
        self._theta_1 = contexts.theta_1.copy()
        self._f_init = z[:, 0]
        self._f_final = z[:, 2]
        self._drop = np.maximum(z[:, 0] - z[:, 2], 1e-6)
        self._approach_to = np.maximum(self._onset_estimate(z) - self.approach_margin, self._theta_1)
        self._phase = np.full(n, _APPROACH)
        self._omega = np.zeros(n)  # deg/s, the commanded speed (ramped: no jerks, no inertial spikes)
        self._f_lp = contexts.f_1.copy()
        self._rate = np.zeros(n)  # lbf/s of weight loss
        self._rest_force = contexts.f_1.copy()
        self._t_pour = np.zeros(n)

    def step(self, theta_t, f_t):
        dt = self._dt
        blend = dt / (dt + self.smooth_s)
        f_prev = self._f_lp
        self._f_lp = f_prev + blend * (np.asarray(f_t, float) - f_prev)
        self._rate += blend * ((f_prev - self._f_lp) / dt - self._rate)
        phase = self._phase
        theta = np.asarray(theta_t, float)

        phase[(phase == _APPROACH) & (theta >= self._approach_to)] = _SEEK
        flowing = self._f_lp < self._rest_force - np.maximum(0.04 * self._drop, 0.005)
        phase[(phase <= _SEEK) & flowing] = _POUR
        self._t_pour += np.where(phase == _POUR, dt, 0.0)
        remaining = self._f_lp - self._f_final
        done = (phase == _POUR) & ((remaining <= np.maximum(self._rate, 0.0) * self.lead_s)
                                   | (self._t_pour > self.max_pour_s) | (theta > 170.0))
        phase[done] = _RETURN

        wanted_rate = self._drop / self.pour_seconds
        # never tilt back while pouring: a granular flow that stops needs the steeper
        # angle of maximal stability to start again
        pour_speed = self.seek_speed * np.clip(1.0 - self._rate / wanted_rate, 0.0, 1.0)
        back = theta - self._theta_1
        target = np.select(
            [phase == _APPROACH, phase == _SEEK, phase == _POUR],
            [np.full_like(theta, self.approach_speed), np.full_like(theta, self.seek_speed), pour_speed],
            -np.clip(back / 0.15, -self.return_speed, self.return_speed))
        # first-order ramp of the speed (0.1 s): the sensed force sees no acceleration spikes
        self._omega += (target - self._omega) * min(1.0, dt / 0.1)
        omega = np.where(phase == _RETURN, np.maximum(self._omega, -self.return_speed), self._omega) * dt
        stop = (phase == _RETURN) & (np.abs(back) < 0.5)
        return omega, stop
