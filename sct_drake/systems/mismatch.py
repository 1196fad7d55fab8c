"""The simulated world's actuators and encoders under model mismatch (``sct_drake.scene.mismatch``).

:class:`MismatchedActuation` sits between the impedance controller's arm torques and the plant: it
delays them by whole control periods, adds torque noise, and subtracts Coulomb friction of the
arm's joints (the world's, the controller does not know it). :class:`EncoderNoise` adds noise to
the arm joint positions that the controllers measure. Noise is drawn per control period from the
trial's seed and the period's index (``numpy``'s seed sequence ``[seed, stream, k]``), so a run is
reproduced exactly and two Contexts never share a generator.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

#: Streams of the per-period noise (besides the parameter streams of scene.mismatch).
TORQUE_NOISE_STREAM = 101
ENCODER_NOISE_STREAM = 102
#: The smallest velocity scale of the smoothed Coulomb friction ``c tanh(v / v_s)`` (rad/s).
MIN_STICTION_SPEED = 0.02
#: The friction's slope ``c / v_s`` is kept below this fraction of ``M_jj / time_step``: an
#: explicit friction torque must not reverse a joint's velocity within one plant step.
MAX_FRICTION_STEP_FRACTION = 0.5


def period_noise(seed: int, stream: int, k: int, size: int, std: float) -> np.ndarray:
    """Gaussian noise of period ``k``: reproducible from ``(seed, stream, k)`` alone."""
    if std <= 0.0:
        return np.zeros(size)
    return np.random.default_rng([int(seed), int(stream), int(k)]).normal(0.0, std, size)


def stiction_speeds(coulomb: np.ndarray, inertia: np.ndarray, time_step: float) -> np.ndarray:
    """Per joint, the velocity scale ``v_s`` of ``c tanh(v / v_s)``: at least
    :data:`MIN_STICTION_SPEED`, and large enough that the slope ``c / v_s`` stays below
    ``MAX_FRICTION_STEP_FRACTION * M_jj / time_step`` (``inertia``: the mass matrix's diagonal)."""
    coulomb, inertia = np.asarray(coulomb, dtype=float), np.asarray(inertia, dtype=float)
    bound = coulomb * time_step / (MAX_FRICTION_STEP_FRACTION * np.maximum(inertia, 1e-9))
    return np.maximum(MIN_STICTION_SPEED, bound)


class MismatchedActuation(LeafSystem):
    """Arm torques as the world's actuators apply them.

    ``arm_torques`` (commanded, one per arm joint) and ``plant_state`` (the world's, for the joint
    velocities at ``velocity_indices``) in; ``arm_torques`` out: the command of ``delay_periods``
    control periods before (zero until then), plus noise of standard deviation ``noise_std``
    drawn every ``period``, minus ``coulomb * tanh(v / stiction_speed)``. With no delay the command
    passes through at once.

    .. pydrake_system::

        name: MismatchedActuation
        input_ports:
        - arm_torques
        - plant_state
        output_ports:
        - arm_torques
    """

    def __init__(
        self,
        n: int,
        state_size: int,
        velocity_indices,
        *,
        period: float,
        delay_periods: int = 0,
        noise_std: float = 0.0,
        coulomb=None,
        stiction_speed=None,
        seed: int = 0,
    ):
        super().__init__()
        self.n, self.delay, self.noise_std, self.seed = int(n), int(delay_periods), float(noise_std), int(seed)
        self._velocity_indices = np.asarray(velocity_indices, dtype=int)
        self.coulomb = np.zeros(self.n) if coulomb is None else np.asarray(coulomb, dtype=float)
        self.stiction_speed = np.full(self.n, MIN_STICTION_SPEED) if stiction_speed is None else np.asarray(stiction_speed, dtype=float)
        self._command = self.DeclareVectorInputPort("arm_torques", self.n)
        self._state = self.DeclareVectorInputPort("plant_state", int(state_size))
        # [delayed commands (oldest last), the held noise, the period counter]
        self._buffer = self.DeclareDiscreteState(self.n * self.delay + self.n + 1)
        self.DeclareVectorOutputPort("arm_torques", self.n, self._calc)
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)

    def _update(self, context: Context, state) -> None:
        x = context.get_discrete_state(self._buffer).get_value()
        k = int(round(x[-1]))
        delayed = x[: self.n * self.delay]
        command = self._command.Eval(context)
        shifted = np.concatenate([command, delayed[: -self.n]]) if self.delay else np.zeros(0)
        noise = period_noise(self.seed, TORQUE_NOISE_STREAM, k, self.n, self.noise_std)
        state.get_mutable_vector(self._buffer).SetFromVector(np.concatenate([shifted, noise, [k + 1]]))

    def friction(self, v: np.ndarray) -> np.ndarray:
        """The Coulomb friction torques at joint velocities ``v`` (opposing them)."""
        return -self.coulomb * np.tanh(np.asarray(v, dtype=float) / self.stiction_speed)

    def _calc(self, context: Context, output: BasicVector) -> None:
        x = context.get_discrete_state(self._buffer).get_value()
        applied = x[self.n * (self.delay - 1) : self.n * self.delay] if self.delay else self._command.Eval(context)
        noise = x[self.n * self.delay : self.n * self.delay + self.n]
        v = self._state.Eval(context)[self._velocity_indices]
        output.SetFromVector(applied + noise + self.friction(v))


class EncoderNoise(LeafSystem):
    """A robot state as its encoders measure it: ``robot_state`` in, the same out with noise of
    standard deviation ``std`` added to the positions at ``position_indices`` (of the robot
    state), drawn every ``period`` and held in between.

    .. pydrake_system::

        name: EncoderNoise
        input_ports:
        - robot_state
        output_ports:
        - robot_state
    """

    def __init__(self, state_size: int, position_indices, *, period: float, std: float, seed: int = 0):
        super().__init__()
        self.size, self.std, self.seed = int(state_size), float(std), int(seed)
        self._indices = np.asarray(position_indices, dtype=int)
        self._input = self.DeclareVectorInputPort("robot_state", self.size)
        self._noise = self.DeclareDiscreteState(len(self._indices) + 1)  # [noise, period counter]
        self.DeclareVectorOutputPort("robot_state", self.size, self._calc)
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), 0.0, self._update)

    def _update(self, context: Context, state) -> None:
        k = int(round(context.get_discrete_state(self._noise).get_value()[-1]))
        noise = period_noise(self.seed, ENCODER_NOISE_STREAM, k, len(self._indices), self.std)
        state.get_mutable_vector(self._noise).SetFromVector(np.concatenate([noise, [k + 1]]))

    def _calc(self, context: Context, output: BasicVector) -> None:
        x = self._input.Eval(context).copy()
        x[self._indices] += context.get_discrete_state(self._noise).get_value()[:-1]
        output.SetFromVector(x)
