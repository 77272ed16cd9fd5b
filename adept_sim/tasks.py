"""Assembly task definitions: the multi-tier peg-in-hole fixture (thesis 5.1), drawn from a seed.

Pure numpy, no PyBullet and no rclpy: adept_sim builds the fixture from a task, the supervisor
reads what the thesis' controller knew of it (the first hole's position; the container centre
for the known-centre strategy), the tests and benchmarks draw tasks from seeds.

Frames: base_link. Layer 1 is the top layer; hole offsets are in the layer's own frame
(centre of the layer, axes along the container's before any turn).
"""

from dataclasses import asdict, dataclass
import json
import math

import numpy as np

CONTAINER_INNER_M = (0.190, 0.200)
LAYER_SIZE_M = (0.160, 0.170)
LAYER_THICKNESS_M = 0.011
PEG_DIAMETER_M = 0.051
HOLE_DIAMETERS_M = (0.058, 0.074)
MAX_ECCENTRICITY_M = 0.0425
# Where the fixture stands: container centre under the arm, floor (top of its base) height.
CONTAINER_CENTRE_M = (0.50, 0.30)
FLOOR_Z_M = 0.125
WALL_HEIGHT_ABOVE_STACK_M = 0.010
# Layers start slightly off the container centre and slightly turned.
INITIAL_SHIFT_M = 0.008
INITIAL_YAW_RAD = math.radians(1.0)
# Reachability: every hole must be reachable with the layers above it slid against the
# walls, with this margin (the layers also turn, and the peg needs room to drop).
REACH_MARGIN_M = 0.003
MAX_LAYERS = 6
_MAX_DRAWS = 10000


class TaskError(ValueError):
    """A task definition that cannot be built or is inconsistent."""


def rotation(yaw: float) -> np.ndarray:
    """2-D rotation by yaw."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True)
class PegInHoleTask:
    """One multi-tier peg-in-hole configuration (all lengths in m, angles in rad)."""

    seed: int
    hole_diameters: tuple
    hole_offsets: tuple            # ((x, y), ...) per layer, layer frame
    layer_shifts: tuple            # ((x, y), ...) layer centre - container centre at start
    layer_yaws: tuple
    container_centre: tuple = CONTAINER_CENTRE_M
    floor_z: float = FLOOR_Z_M
    name: str = 'peg_in_hole'

    @property
    def layers(self) -> int:
        """Number of layers."""
        return len(self.hole_diameters)

    def layer_top_z(self, layer: int) -> float:
        """Height of the top face of layer `layer` (1 = top) at rest in the stack."""
        self._check_layer(layer)
        return self.floor_z + (self.layers - layer + 1) * LAYER_THICKNESS_M

    def layer_centre(self, layer: int) -> np.ndarray:
        """Return the initial xy of a layer's centre."""
        self._check_layer(layer)
        return np.array(self.container_centre) + np.array(self.layer_shifts[layer - 1])

    def hole_position(self, layer: int) -> np.ndarray:
        """Return the initial xy of a layer's hole centre (base frame)."""
        self._check_layer(layer)
        return self.layer_centre(layer) + rotation(self.layer_yaws[layer - 1]) \
            @ np.array(self.hole_offsets[layer - 1])

    def clearance(self, layer: int) -> float:
        """Radial clearance of the peg in a layer's hole."""
        self._check_layer(layer)
        return (self.hole_diameters[layer - 1] - PEG_DIAMETER_M) / 2.0

    def eccentricities(self) -> list:
        """Distance of each hole from its layer's centre."""
        return [float(math.hypot(*offset)) for offset in self.hole_offsets]

    def _check_layer(self, layer: int) -> None:
        if not 1 <= layer <= self.layers:
            raise TaskError(f'layer {layer} out of 1..{self.layers}')

    def approach_point(self) -> np.ndarray:
        """Return an xy over layer 1 where the peg lands clear of its hole (thesis M1).

        The point lies one hole radius plus one peg radius (and 3 mm) from the first hole, in
        the direction that keeps the peg farthest inside the layer.
        """
        hole = self.hole_position(1)
        centre = self.layer_centre(1)
        distance = self.hole_diameters[0] / 2 + PEG_DIAMETER_M / 2 + 0.003
        half = np.array(LAYER_SIZE_M) / 2 - PEG_DIAMETER_M / 2
        best, best_margin = None, -np.inf
        for angle in np.linspace(0.0, 2 * math.pi, 32, endpoint=False):
            point = hole + distance * np.array([math.cos(angle), math.sin(angle)])
            margin = float(np.min(half - np.abs(point - centre)))
            if margin > best_margin:
                best, best_margin = point, margin
        return best

    def to_json(self) -> str:
        """Return the task as one JSON object (what adept_sim publishes on /scene/task)."""
        data = asdict(self)
        data['layers'] = self.layers
        data['first_hole'] = self.hole_position(1).tolist()
        data['approach'] = self.approach_point().tolist()
        data['layer_tops'] = [self.layer_top_z(i) for i in range(1, self.layers + 1)]
        return json.dumps(data)

    @classmethod
    def from_json(cls, text: str) -> 'PegInHoleTask':
        """Parse a task written by to_json; derived fields are recomputed, not trusted."""
        try:
            data = json.loads(text)
            return cls(seed=int(data['seed']),
                       hole_diameters=tuple(float(d) for d in data['hole_diameters']),
                       hole_offsets=tuple(tuple(map(float, o)) for o in data['hole_offsets']),
                       layer_shifts=tuple(tuple(map(float, s)) for s in data['layer_shifts']),
                       layer_yaws=tuple(float(y) for y in data['layer_yaws']),
                       container_centre=tuple(map(float, data['container_centre'])),
                       floor_z=float(data['floor_z']), name=str(data.get('name',
                                                                         'peg_in_hole')))
        except (KeyError, TypeError, ValueError) as error:
            raise TaskError(f'not a peg-in-hole task: {error}') from None


def _reachable(world_hole: np.ndarray, task_so_far: list) -> bool:
    """Whether the peg at world_hole fits every hole above with its layer slid to it."""
    room = (np.array(CONTAINER_INNER_M) - np.array(LAYER_SIZE_M)) / 2 - REACH_MARGIN_M
    centre = np.array(CONTAINER_CENTRE_M)
    for offset, diameter in task_so_far:
        # Layer shift that puts this hole at world_hole, with the peg anywhere in the
        # clearance: |world_hole - centre - offset| <= room + clearance per axis.
        clearance = max(0.0, (diameter - PEG_DIAMETER_M) / 2 - REACH_MARGIN_M)
        if np.any(np.abs(world_hole - centre - np.array(offset)) > room + clearance):
            return False
    return True


def peg_in_hole_task(seed: int, *, layers: int = MAX_LAYERS, hole_diameters=None,
                     max_eccentricity: float = MAX_ECCENTRICITY_M) -> PegInHoleTask:
    """Draw a peg-in-hole configuration from a seed.

    hole_diameters: one value (every layer), one per layer, or None (each layer 58 or 74 mm,
    drawn). Every hole is at most max_eccentricity off its layer's centre (per axis) and is
    physically reachable: with the layers above slid in the container, the peg fits through
    all of them over it.
    """
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise TaskError(f'seed must be a non-negative integer, got {seed!r}')
    if not 1 <= int(layers) <= MAX_LAYERS:
        raise TaskError(f'layers must be 1..{MAX_LAYERS}, got {layers}')
    layers = int(layers)
    rng = np.random.default_rng([int(seed), 5])
    if hole_diameters is None or (not np.isscalar(hole_diameters)
                                  and len(hole_diameters) == 0):
        diameters = [float(rng.choice(HOLE_DIAMETERS_M)) for _ in range(layers)]
    else:
        values = [float(hole_diameters)] if np.isscalar(hole_diameters) \
            else [float(d) for d in hole_diameters]
        if len(values) == 1:
            values = values * layers
        if len(values) != layers:
            raise TaskError(f'hole_diameters needs 1 or {layers} values, got {len(values)}')
        diameters = values
    for d in diameters:
        if not PEG_DIAMETER_M + 0.001 <= d <= LAYER_SIZE_M[0] - 2 * max_eccentricity:
            raise TaskError(f'hole diameter {d * 1e3:.1f} mm does not fit: the peg needs '
                            f'{(PEG_DIAMETER_M + 0.001) * 1e3:.0f} mm, the layer leaves '
                            f'{(LAYER_SIZE_M[0] - 2 * max_eccentricity) * 1e3:.0f} mm')
    if not 0.0 <= max_eccentricity <= MAX_ECCENTRICITY_M:
        raise TaskError(f'max_eccentricity must be 0..{MAX_ECCENTRICITY_M} m')
    offsets, shifts, yaws, above = [], [], [], []
    for diameter in diameters:
        shift = rng.uniform(-INITIAL_SHIFT_M, INITIAL_SHIFT_M, 2)
        yaw = float(rng.uniform(-INITIAL_YAW_RAD, INITIAL_YAW_RAD))
        for _ in range(_MAX_DRAWS):
            offset = rng.uniform(-max_eccentricity, max_eccentricity, 2)
            world = np.array(CONTAINER_CENTRE_M) + shift + rotation(yaw) @ offset
            if _reachable(world, above):
                break
        else:
            raise TaskError(f'seed {seed}: no reachable hole drawn for layer {len(offsets) + 1}')
        offsets.append(tuple(float(v) for v in offset))
        shifts.append(tuple(float(v) for v in shift))
        yaws.append(yaw)
        above.append((offset, diameter))
    return PegInHoleTask(seed=int(seed), hole_diameters=tuple(diameters),
                         hole_offsets=tuple(offsets), layer_shifts=tuple(shifts),
                         layer_yaws=tuple(yaws))
