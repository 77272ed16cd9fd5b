"""What the supervisor knows of a layered task in advance (adept_sim.fixtures.layers).

Shared by the assemblies built on the stack of holed layers: the thesis' controller knew the
first hole and, with a known centre, where the search starts; never more.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PegKnowledge:
    """What the controller knows of the fixture in advance (thesis: the first hole).

    first_hole: xy of layer 1's hole; approach: xy over layer 1 clear of it; layer1_top_z;
    layers; clearances per layer (improved strategy); centre: the search centre, known
    (improved strategy) or None (found by boundary location).
    """

    layers: int
    first_hole: tuple
    approach: tuple
    layer1_top_z: float
    clearances: tuple
    centre: tuple = None

    @classmethod
    def from_task(cls, task, *, known_centre: bool) -> 'PegKnowledge':
        """From a LayeredTask; the centre is what boundary location would find."""
        centre = None
        if known_centre:
            centre = tuple(np.array(task.container_centre) + np.array(task.hole_offsets[0]))
        return cls(layers=task.layers, first_hole=tuple(task.hole_position(1)),
                   approach=tuple(task.approach_point()), layer1_top_z=task.layer_top_z(1),
                   clearances=tuple(task.clearance(i) for i in range(1, task.layers + 1)),
                   centre=centre)
