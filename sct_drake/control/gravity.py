"""Gravity's generalized forces on a plant, computed once per configuration for all its users.

The arm's impedance law and the hand's finger PD both need ``CalcGravityGeneralizedForces`` of the
same control plant, every 4 ms, at the same measured state. A :class:`GravityForces` given to both
(``sct_drake.station.diagram``) computes it once: the second user at the same positions gets the
first one's result. The value is a function of the positions alone (in contexts with the plant's
default parameters, as the controllers' scratch contexts are), so a result is the same to the bit
whoever computed it; the positions are compared by their bytes.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import Context


class GravityForces:
    """``plant.CalcGravityGeneralizedForces`` of one plant, the latest configuration's kept."""

    def __init__(self, plant):
        self.plant = plant
        #: (the positions' bytes, the forces) of the latest computation: one tuple, replaced whole.
        self._latest: tuple[bytes, np.ndarray] | None = None

    def at(self, context: Context, q: np.ndarray, *, positions_set: bool = False) -> np.ndarray:
        """The generalized forces of gravity at positions ``q`` (read-only): the latest result
        again where ``q`` is the same to the bit, else computed in ``context`` (a context of the
        plant; its positions are set to ``q`` here unless ``positions_set``)."""
        key = np.ascontiguousarray(q, dtype=float).tobytes()
        latest = self._latest
        if latest is not None and latest[0] == key:
            return latest[1]
        if not positions_set:
            self.plant.SetPositions(context, q)
        forces = self.plant.CalcGravityGeneralizedForces(context)
        forces.flags.writeable = False
        self._latest = (key, forces)
        return forces
