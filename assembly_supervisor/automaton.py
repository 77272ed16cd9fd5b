"""Hybrid-automaton engine (thesis 5.3): discrete states, one continuous behaviour per state.

Pure Python and numpy, no rclpy. An automaton is declared as states (optionally with
substates, as the thesis' StateCharts), each leaf with a behaviour that produces the
controller command every tick, transitions fired by events (guards over the sensed wrench,
the pose, time and the automaton's memory) with actions, and final states with declared
outcomes. Declarations are validated on construction. `tick` is called once per control
cycle with sim time and never blocks.
"""

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
import math
from typing import Callable, Optional

import numpy as np

NAN4 = np.full(4, np.nan)


class AutomatonError(ValueError):
    """An automaton declaration that cannot run (unknown target, unreachable state, ...)."""


@dataclass(frozen=True)
class Sense:
    """What the automaton sees each tick: sim time, the TCP pose and the sensed wrench.

    pose = (x, y, z, yaw) of the robot's TCP; wrench = (Fx, Fy, Fz, Mz) that the environment
    exerts on the tool, base axes (ft_sensor's /ft_sensor/wrench): pressing down on a layer
    gives Fz > 0. tilt = (Mx, My) of that wrench about the tool point (a push up at x > 0
    of the tool point gives My < 0); zero where the caller has no tilt moments.
    """

    t: float
    pose: np.ndarray
    wrench: np.ndarray
    tilt: np.ndarray = field(default_factory=lambda: np.zeros(2))


@dataclass(frozen=True)
class Command:
    """What the controller should do: attractor pose and velocity, per-axis force override.

    force: NaN on an axis keeps the spring, a number replaces it by that constant force.
    enabled False: stop and apply zero effort (thesis ACCEPT). gripper: None leaves it,
    False opens, True closes.
    """

    pose: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(4))
    force: np.ndarray = field(default_factory=lambda: NAN4.copy())
    enabled: bool = True
    gripper: Optional[bool] = None

    def at(self, dt: float) -> np.ndarray:
        """Return the attractor pose dt seconds later, moving at the command's velocity."""
        return self.pose + self.velocity * dt


class Context:
    """What guards, actions and behaviours read and write."""

    def __init__(self, params: dict) -> None:
        self.params = params
        self.memory = {}
        self.sense = None
        self.state_entered = 0.0       # sim time the active leaf was entered
        self.started = 0.0
        self.behaviour = None          # the active leaf's behaviour
        self.last_command = None

    @property
    def t_in_state(self) -> float:
        """Seconds in the active leaf state."""
        return self.sense.t - self.state_entered

    @property
    def fz(self) -> float:
        """Sensed vertical force of the environment on the tool (pressing down: > 0)."""
        return float(self.sense.wrench[2])

    @property
    def z(self) -> float:
        """Height of the TCP."""
        return float(self.sense.pose[2])


class Behaviour(ABC):
    """A continuous control law for one state: start() on entry, then tick() every cycle.

    `status` is None while running and one of the behaviour's declared STATUSES when it has
    finished ('arrived', 'located', 'exhausted', ...); transitions declared with a status
    fire on it, and the automaton checks at load time that the state's behaviour declares
    that status. Setting an undeclared status is an error.
    """

    STATUSES: tuple = ()

    def __init__(self) -> None:
        self._status = None
        self.hold = None               # the robot's pose on entry
        self.t0 = 0.0                  # sim time of entry

    @property
    def status(self) -> Optional[str]:
        """None while running, else the declared status the behaviour finished with."""
        return self._status

    @status.setter
    def status(self, value: Optional[str]) -> None:
        if value is not None and value not in self.STATUSES:
            raise AutomatonError(f"{type(self).__name__} has no status '{value}' (declared: "
                                 f"{', '.join(self.STATUSES) or 'none'})")
        self._status = value

    def start(self, ctx: Context) -> None:
        """Enter the state: note the robot's pose and the time."""
        self.status = None
        self.hold = np.array(ctx.sense.pose, float)
        self.t0 = ctx.sense.t

    @abstractmethod
    def tick(self, ctx: Context) -> Command:
        """Return the command of this cycle."""


@dataclass
class Transition:
    """On `event`, when guard(ctx) holds: run action(ctx), go to choose(ctx) in targets.

    targets lists every state the transition may lead to (validated); choose picks one at
    run time (default: the only one). values(ctx) adds guard figures to the event record.
    status: the transition fires when the state's behaviour finishes with this declared
    status (and guard, if given, holds too); see on_status.
    """

    event: str
    guard: Optional[Callable]
    targets: tuple
    action: Optional[Callable] = None
    choose: Optional[Callable] = None
    values: Optional[Callable] = None
    status: Optional[str] = None

    def holds(self, state: 'State', ctx: 'Context') -> bool:
        """Whether the transition fires now from `state`."""
        if self.status is not None and state.behaviour.status != self.status:
            return False
        return self.guard is None or bool(self.guard(ctx))


def on_status(status: str, targets: tuple, *, event: str = None, **kwargs) -> Transition:
    """Return a transition taken when the state's behaviour finishes with `status` (validated)."""
    return Transition(event or status, kwargs.pop('guard', None), tuple(targets),
                      status=status, **kwargs)


@dataclass
class State:
    """A discrete state: a leaf with a behaviour, or a composite with substates.

    initial(ctx) picks the entry substate of a composite among its substates (default: the
    first). outcome marks a final state. timeout_s: per-state limit (None: none).
    """

    name: str
    behaviour: Optional[Behaviour] = None
    transitions: list = field(default_factory=list)
    substates: list = field(default_factory=list)
    initial: Optional[Callable] = None
    outcome: Optional[str] = None
    timeout_s: Optional[float] = None
    on_enter: Optional[Callable] = None


@dataclass(frozen=True)
class TransitionRecord:
    """One transition that happened (published on /assembly/events)."""

    time: float
    source: str
    target: str
    event: str
    values: dict

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return {'time': round(self.time, 6), 'from': self.source, 'to': self.target,
                'event': self.event, 'guard': self.values}


class Automaton:
    """A validated hybrid automaton, run by tick()."""

    def __init__(self, name: str, states: list, initial: str, outcomes: tuple, *,
                 params: dict = None, timeout_s: float = None) -> None:
        self.name = name
        # Every automaton can be aborted, and can fail (timeouts, a broken graph).
        self.outcomes = tuple(outcomes) + tuple(o for o in ('aborted', 'failed')
                                                if o not in outcomes)
        self.timeout_s = timeout_s
        self.top = {}
        self.parent = {}
        self.states = {}
        for state in states:
            self._register(state, None)
        if initial not in self.top:
            raise AutomatonError(f"{name}: initial state '{initial}' is not declared")
        self.initial = initial
        self._validate()
        self.ctx = Context(dict(params or {}))
        self.path = []                  # active states, outermost first
        self.finished = False
        self.outcome = None
        self.reason = ''
        self.history = []
        self.final_pose = None
        self._entered = {}
        self.time_in = {}               # seconds spent per top-level state
        self.time_in_leaf = {}          # ... and per active configuration

    # --- declaration ---------------------------------------------------------------------
    def _register(self, state: State, parent: Optional[State]) -> None:
        full = state.name if parent is None else f'{self._full(parent)}/{state.name}'
        if not state.name or '/' in state.name:
            raise AutomatonError(f"{self.name}: bad state name '{state.name}'")
        if full in self.states:
            raise AutomatonError(f"{self.name}: state '{full}' declared twice")
        self.states[full] = state
        self.parent[id(state)] = parent
        if parent is None:
            self.top[state.name] = state
        if state.substates and state.behaviour is not None:
            raise AutomatonError(f"{self.name}: composite state '{full}' cannot have a "
                                 f'behaviour of its own')
        if not state.substates and state.behaviour is None and state.outcome is None:
            raise AutomatonError(f"{self.name}: state '{full}' has no behaviour")
        for sub in state.substates:
            self._register(sub, state)

    def _full(self, state: State) -> str:
        parent = self.parent.get(id(state))
        return state.name if parent is None else f'{self._full(parent)}/{state.name}'

    def _resolve(self, source: State, target: str) -> State:
        parent = self.parent.get(id(source))
        siblings = parent.substates if parent is not None else []
        for sibling in siblings:
            if sibling.name == target:
                return sibling
        if target in self.top:
            return self.top[target]
        raise AutomatonError(f"{self.name}: state '{self._full(source)}' has a transition to "
                             f"unknown state '{target}'")

    def _validate(self) -> None:
        for full, state in self.states.items():
            if state.outcome is not None:
                if state.outcome not in self.outcomes:
                    raise AutomatonError(f"{self.name}: state '{full}' has undeclared outcome "
                                         f"'{state.outcome}' (declared: "
                                         f"{', '.join(self.outcomes)})")
                if state.transitions or state.substates:
                    raise AutomatonError(f"{self.name}: final state '{full}' cannot have "
                                         f'transitions or substates')
            for transition in state.transitions:
                if not transition.targets:
                    raise AutomatonError(f"{self.name}: transition '{transition.event}' of "
                                         f"'{full}' has no target")
                if transition.guard is None and transition.status is None:
                    raise AutomatonError(f"{self.name}: transition '{transition.event}' of "
                                         f"'{full}' has neither a guard nor a status")
                if transition.status is not None:
                    statuses = state.behaviour.STATUSES if state.behaviour is not None else ()
                    if transition.status not in statuses:
                        raise AutomatonError(
                            f"{self.name}: transition '{transition.event}' of '{full}' waits "
                            f"for status '{transition.status}', which its behaviour does not "
                            f"declare (declared: {', '.join(statuses) or 'none'})")
                for target in transition.targets:
                    self._resolve(state, target)
        # Reachability from the initial state through transitions and composite entries.
        seen, stack = set(), [self.top[self.initial]]
        while stack:
            state = stack.pop()
            if id(state) in seen:
                continue
            seen.add(id(state))
            stack.extend(state.substates[:1] if state.initial is None else state.substates)
            for transition in state.transitions:
                stack.extend(self._resolve(state, t) for t in transition.targets)
            # A substate's parent is active with it: the parent's transitions count.
            parent = self.parent.get(id(state))
            if parent is not None:
                stack.append(parent)
        unreachable = [full for full, s in self.states.items() if id(s) not in seen]
        if unreachable:
            raise AutomatonError(f"{self.name}: unreachable states: {', '.join(unreachable)}")

    # --- running -------------------------------------------------------------------------
    @property
    def state_name(self) -> str:
        """The active configuration, e.g. 'S3/rectangular_search'."""
        return '/'.join(s.name for s in self.path) if self.path else ''

    @property
    def memory(self) -> dict:
        """Return what the automaton remembers: layer counter, z0, search variables."""
        return self.ctx.memory

    def start(self, sense: Sense) -> None:
        """Enter the initial state at sense.t."""
        self.ctx.sense = sense
        self.ctx.started = sense.t
        self._enter(self.top[self.initial], sense.t)
        self.history.append(TransitionRecord(sense.t, '', self.state_name, 'start', {}))

    def _enter(self, state: State, t: float) -> None:
        old = self.path
        self.path = self._ancestors(state)
        kept = 0
        while kept < min(len(old), len(self.path) - 1) and old[kept] is self.path[kept]:
            kept += 1                   # a move between siblings keeps their parent active
        for entered in self.path[kept:]:
            self._entered[id(entered)] = t
            if entered.on_enter is not None:
                entered.on_enter(self.ctx)
        while self.path[-1].substates:
            composite = self.path[-1]
            name = composite.initial(self.ctx) if composite.initial is not None \
                else composite.substates[0].name
            sub = next((s for s in composite.substates if s.name == name), None)
            if sub is None:
                raise AutomatonError(f"{self.name}: '{self._full(composite)}' chose unknown "
                                     f"initial substate '{name}'")
            self._entered[id(sub)] = t
            if sub.on_enter is not None:
                sub.on_enter(self.ctx)
            self.path.append(sub)
        leaf = self.path[-1]
        self.ctx.state_entered = t
        self.ctx.behaviour = leaf.behaviour
        if leaf.behaviour is not None:
            leaf.behaviour.start(self.ctx)
        if leaf.outcome is not None:
            self._finish(leaf.outcome, self.ctx.memory.get('reason', ''))

    def _ancestors(self, state: State) -> list:
        chain = [state]
        while self.parent.get(id(chain[0])) is not None:
            chain.insert(0, self.parent[id(chain[0])])
        return chain

    def _finish(self, outcome: str, reason: str) -> None:
        self.finished = True
        self.outcome = outcome
        self.reason = reason

    def fail(self, reason: str, outcome: str = 'failed') -> None:
        """End at once with a declared outcome (default 'failed') and the reason."""
        if outcome not in self.outcomes:
            raise AutomatonError(f"{self.name}: undeclared outcome '{outcome}'")
        if not self.finished:
            self._finish(outcome, reason)

    def abort(self, reason: str = 'aborted on request') -> None:
        """Stop at once with outcome 'aborted'."""
        if not self.finished:
            self._finish('aborted', reason)

    def tick(self, sense: Sense) -> tuple:
        """One cycle: check events, take at most one transition, run the behaviour.

        Returns (command, records of the transitions taken this tick).
        """
        ctx = self.ctx
        dt = sense.t - ctx.sense.t if ctx.sense is not None else 0.0
        ctx.sense = sense
        records = []
        if self.path:
            top, leaf = self.path[0].name, self.state_name
            self.time_in[top] = self.time_in.get(top, 0.0) + max(0.0, dt)
            self.time_in_leaf[leaf] = self.time_in_leaf.get(leaf, 0.0) + max(0.0, dt)
        if not self.finished:
            self._check_timeouts(sense)
        if not self.finished:
            record = self._fire(sense)
            if record is not None:
                records.append(record)
                self.history.append(record)
        if self.finished:
            return self._final_command(), records
        command = self.path[-1].behaviour.tick(ctx)
        ctx.last_command = command
        return command, records

    def _final_command(self) -> Command:
        # ACCEPT stops and zeroes the effort; any other end holds where the robot stopped.
        if self.final_pose is None:
            self.final_pose = np.array(self.ctx.sense.pose, float)
        return Command(pose=self.final_pose.copy(), enabled=self.outcome != 'assembled')

    def _check_timeouts(self, sense: Sense) -> None:
        if self.timeout_s is not None and sense.t - self.ctx.started > self.timeout_s:
            self._finish('failed', f'overall timeout: {self.timeout_s:g} s, in '
                                   f'{self.state_name}')
            return
        for state in self.path:
            if state.timeout_s is not None \
                    and sense.t - self._entered[id(state)] > state.timeout_s:
                self._finish('failed', f'timeout: {state.timeout_s:g} s in '
                                       f'{self._full(state)}')
                return

    def _fire(self, sense: Sense) -> Optional[TransitionRecord]:
        ctx = self.ctx
        for state in self.path:                 # outer states first (StateCharts)
            for transition in state.transitions:
                if not transition.holds(state, ctx):
                    continue
                values = self._values(transition)
                source = self.state_name
                if transition.action is not None:
                    transition.action(ctx)
                name = transition.choose(ctx) if transition.choose is not None \
                    else transition.targets[0]
                if name not in transition.targets:
                    raise AutomatonError(f"{self.name}: transition '{transition.event}' chose "
                                         f"undeclared target '{name}'")
                target = self._resolve(state, name)
                self._enter(target, sense.t)
                return TransitionRecord(sense.t, source, self.state_name, transition.event,
                                        values)
        return None

    def _values(self, transition: Transition) -> dict:
        ctx = self.ctx
        values = {'fz': round(ctx.fz, 3), 'z': round(ctx.z, 6),
                  'x': round(float(ctx.sense.pose[0]), 6),
                  'y': round(float(ctx.sense.pose[1]), 6)}
        if transition.values is not None:
            values.update({k: (round(v, 6) if isinstance(v, float) else v)
                           for k, v in transition.values(ctx).items()})
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in values.items()}
