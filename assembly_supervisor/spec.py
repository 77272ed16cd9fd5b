"""What the supervisor needs of an assembly (its ASSEMBLY), and the parameters all share.

An automaton module (one per assembly, registered in adept_common.registry) defines
ASSEMBLY = AssemblySpec(...): the name; its parameter set (a subclass of AssemblyParams,
declared on the supervisor as `<name>.*`, which adds the common `controller` and `rcc`);
build(task, params) -> Automaton; figures(automaton) -> dict of result figures; and
optionally controller_settings(params) -> the nac_controller gains the assembly runs with
(the controller's defaults otherwise), set at every start so that no assembly inherits
another's gains.
"""

from dataclasses import dataclass, fields
from typing import Callable

from adept_common import registry
from adept_common.params import param, ParamSet
from adept_nac.admittance import DEFAULT_ADMITTANCE
from assembly_supervisor.assembly import AssemblyRun, ForceLimits

CONTROLLERS = ('nac', 'nac_original', 'ifc')
RCC_SETTINGS = ('compliant', 'locked')


@dataclass(frozen=True)
class AssemblyParams(ParamSet):
    """Parameters every assembly has: the control law and the RCC during the assembly."""

    controller: str = param('nac', 'control law while the assembly runs (nac_controller mode)',
                            choices=CONTROLLERS)
    rcc: str = param('locked', 'the RCC below the sensor while the assembly runs',
                     choices=RCC_SETTINGS)
    max_force_n: float = param(300.0, 'force limit: a sensed force above it for longer than '
                               'limit_allowance_s ends the assembly, the robot backed off',
                               low=10.0, high=1000.0)
    max_torque_nm: float = param(10.0, 'the same for the sensed z moment', low=0.1, high=50.0)
    limit_allowance_s: float = param(0.05, 'how long the limits may be exceeded (impact peaks '
                                     'of landings last a few ms)', low=0.0, high=1.0)


def default_controller_settings(params: 'AssemblyParams') -> dict:
    """Return the controller's default admittance gains (nac_controller parameter names)."""
    return {name: list(value) for name, value in DEFAULT_ADMITTANCE.items()}


def settings_with(**overrides) -> dict:
    """Return the default admittance gains, some replaced (for controller_settings)."""
    settings = default_controller_settings(None)
    settings.update({name: [float(v) for v in value] for name, value in overrides.items()})
    return settings


@dataclass(frozen=True)
class AssemblySpec:
    """An assembly as the supervisor runs it."""

    name: str
    params: type                  # an AssemblyParams subclass
    build: Callable               # (task, params) -> Automaton
    figures: Callable             # automaton -> dict of figures
    description: str = ''
    controller_settings: Callable = default_controller_settings   # params -> gains dict
    # The figure a campaign's table reports as the row's time (a figure or a result field).
    table_time: str = 'total_time_s'

    def create_params(self, **values) -> AssemblyParams:
        """Return validated parameters (ParamError on a bad value)."""
        return self.params.create(**values)

    def run(self, task, params: AssemblyParams) -> AssemblyRun:
        """Return a fresh AssemblyRun of this assembly on a task."""
        return AssemblyRun(self.build(task, params), task=self.name, seed=task.seed,
                           controller=params.controller, rcc=params.rcc,
                           limits=ForceLimits(params.max_force_n, params.max_torque_nm,
                                              params.limit_allowance_s),
                           strategy=getattr(params, 'strategy', ''), figures=self.figures,
                           parameters={f.name: getattr(params, f.name) for f in fields(params)})


def load(name: str) -> tuple:
    """(AssemblySpec, FixtureSpec) of a registered assembly."""
    return registry.assembly(name), registry.fixture(name)


def task_from_json(text: str):
    """Return the task object of a /scene/task JSON (any registered assembly), or None for none.

    ValueError for anything else: not JSON, not an object, a task its fixture cannot read.
    """
    import json
    data = json.loads(text)
    if not isinstance(data, dict) or not isinstance(data.get('name', ''), str):
        raise ValueError(f'not a task description: {text[:60]!r}')
    name = data.get('name', '')
    if not name:
        return None
    try:
        return registry.fixture(name).task_from_json(text)
    except (KeyError, TypeError, AttributeError, IndexError) as error:
        raise ValueError(f'a {name} task its fixture cannot read ({error!r})') from None
