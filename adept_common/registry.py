"""The assembly registry: one registration line per assembly, plug-ins from outside too.

An assembly is two modules: its fixture module (adept_sim side: the seeded task, its JSON,
the part in the gripper, the fixture builder and its markers; it defines FIXTURE) and its
automaton module (supervisor side: parameters, automaton factory, figures; it defines
ASSEMBLY). A Registration names both; modules are imported only when asked for, so the
simulator never imports the supervisor side and nothing here imports either.

Plug-ins: the environment variable FGA_ASSEMBLY_PLUGINS lists Python files or modules
(os.pathsep-separated), each defining REGISTRATIONS = (Registration(...), ...); their module
names may be file paths relative to the plug-in file. Every process of a graph inherits it.
"""

from dataclasses import dataclass
import importlib
import importlib.util
import os
from pathlib import Path
import re
import sys

PLUGINS_ENV = 'FGA_ASSEMBLY_PLUGINS'
NAME_PATTERN = re.compile(r'^[a-z][a-z0-9_]*$')


class RegistryError(ValueError):
    """An unknown assembly, a malformed registration or a plug-in that cannot be loaded."""


@dataclass(frozen=True)
class Registration:
    """One assembly: its name and the modules (dotted names or .py paths) of its two sides."""

    name: str
    fixture: str
    automaton: str

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not NAME_PATTERN.match(self.name):
            raise RegistryError(f"assembly name '{self.name}' must be lower case letters, "
                                'digits and underscores')


# The registration lines of the assemblies shipped with the package.
BUILTIN = (
    Registration('peg_in_hole', 'adept_sim.fixtures.peg_in_hole',
                 'assembly_supervisor.assemblies.peg_in_hole'),
    Registration('forward_clutch', 'adept_sim.fixtures.forward_clutch',
                 'assembly_supervisor.assemblies.forward_clutch'),
    Registration('sun_gear', 'adept_sim.fixtures.sun_gear',
                 'assembly_supervisor.assemblies.sun_gear'),
    Registration('peg_in_maze', 'adept_sim.fixtures.peg_in_maze',
                 'assembly_supervisor.assemblies.peg_in_maze'),
)


def _module_name_for(path: Path) -> str:
    return 'fga_plugin_' + re.sub(r'\W', '_', str(path.resolve()))


def load_module(spec: str, base: Path = None):
    """Import a module by dotted name or by .py file path (relative to base); cached."""
    if spec.endswith('.py') or os.sep in spec:
        path = Path(spec)
        if not path.is_absolute() and base is not None:
            path = base / path
        if not path.is_file():
            raise RegistryError(f'plug-in module {path} does not exist')
        name = _module_name_for(path)
        if name in sys.modules:
            return sys.modules[name]
        loader_spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(loader_spec)
        sys.modules[name] = module
        try:
            loader_spec.loader.exec_module(module)
        except Exception as error:                 # noqa: B902 - a plug-in's own failure
            del sys.modules[name]
            raise RegistryError(f'plug-in module {path} failed to load: {error}') from error
        return module
    try:
        return importlib.import_module(spec)
    except ImportError as error:
        raise RegistryError(f"module '{spec}' cannot be imported: {error}") from error


def _plugin_registrations() -> list:
    found = []
    for entry in [e for e in os.environ.get(PLUGINS_ENV, '').split(os.pathsep) if e]:
        module = load_module(entry)
        base = Path(module.__file__).resolve().parent
        registrations = getattr(module, 'REGISTRATIONS', None)
        if not registrations:
            raise RegistryError(f'plug-in {entry} defines no REGISTRATIONS')
        for registration in registrations:
            if not isinstance(registration, Registration):
                raise RegistryError(f'plug-in {entry}: REGISTRATIONS must hold Registration')
            found.append((registration, base))
    return found


def registrations() -> dict:
    """Return {name: (Registration, base folder or None)}: the built-in ones and plug-ins."""
    table = {}
    for registration, base in [(r, None) for r in BUILTIN] + _plugin_registrations():
        if registration.name in table:
            raise RegistryError(f"assembly '{registration.name}' is registered twice")
        table[registration.name] = (registration, base)
    return table


def names() -> tuple:
    """Names of every registered assembly, in registration order."""
    return tuple(registrations())


def _entry(name: str) -> tuple:
    table = registrations()
    if name not in table:
        raise RegistryError(f"unknown assembly '{name}'; registered: {', '.join(table)}")
    return table[name]


def fixture(name: str):
    """Return the FIXTURE of a registered assembly (imports its fixture module)."""
    registration, base = _entry(name)
    return _attribute(load_module(registration.fixture, base), 'FIXTURE', registration)


def assembly(name: str):
    """Return the ASSEMBLY spec of a registered assembly; imports its automaton module."""
    registration, base = _entry(name)
    return _attribute(load_module(registration.automaton, base), 'ASSEMBLY', registration)


def _attribute(module, attribute: str, registration: Registration):
    value = getattr(module, attribute, None)
    if value is None:
        raise RegistryError(f"{module.__name__} (assembly '{registration.name}') defines no "
                            f'{attribute}')
    if getattr(value, 'name', None) != registration.name:
        raise RegistryError(f'{module.__name__}.{attribute} is named '
                            f"'{getattr(value, 'name', None)}', registered as "
                            f"'{registration.name}'")
    return value
