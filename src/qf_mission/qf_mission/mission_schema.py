"""The structure of a mission file as pydantic models, and how their refusals read.

pydantic checks the structure of a mission file (``docs/mission-format.md``) with
these models: every mapping has exactly its keys (``extra='forbid'``), every value
its type (strict: no string for a number, no bool for an integer, no float for an
id), numbers are finite (``allow_inf_nan=False``) and within their bounds (> 0,
:data:`MAX_LENGTH`, the ``uint32`` of ids), vectors have their length, legs are
told apart by ``phase`` and faults by ``kind`` (a kill by ``target``) as
discriminated unions.  What a mission means is checked by qf once the structure
holds (:mod:`~.mission_file`: legs chained into a plan, separations, reshape
transitions, faults against the mission; :mod:`~.checks`: the plan as a whole).

A refusal names the field path in the document, as qf's own checks do
(``formations[1].plan.legs[2].duration``), and says what was expected and what was
found: :func:`~.refusals.refusal` words pydantic's first error from the markers
beside each type (:class:`Says`, :class:`SaysNumber`, :class:`SaysTag`) and the
``what`` and keys of each model.

:func:`json_schema` exports the models as the JSON Schema ``docs/mission.schema.json``
(``tools/mission_schema.py``), which editors use to complete and check a mission.

Frames and units: positions in the ``world`` frame (ENU, z up) [m], times in
seconds of mission time, yaw [rad] about world z, speeds [m/s], masses [kg].

This module does not import rclpy.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar, Literal, get_args

from annotated_types import Ge, Gt, Le, Lt, MaxLen, MinLen
from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    StringConstraints,
    Tag,
)
from pydantic.json_schema import GenerateJsonSchema, JsonSchemaValue
from pydantic_core import core_schema

from qf_core.vocabulary import FLIGHT_PHASES, KillTarget, Phase, Scheme, SlotShape
from qf_mission.disturbance import DisturbanceConfig
from qf_mission.model import (
    DEFAULT_LEADER_BLEND,
    DEFAULT_MAX_SPEED,
    DEFAULT_MIN_SWEEP_PERIOD,
    DEFAULT_SAMPLE_DT,
    MISSION_NAME_PATTERN,
    FaultKind,
)

MAX_ID = 2**32 - 1
"""The largest quadcopter or formation number: the messages carry them as ``uint32``."""
MAX_LENGTH = 1e6
"""[m] bound on every position coordinate, offset and length of a mission (1000 km):
beyond it a file describes no formation flight, and the plan checks' squared
distances would leave the floats."""
MAX_MISSION_TIME = 86_400.0
"""[s] the latest mission time a plan or a cut may reach (a day): mission times
become timers and ROS times (int64 nanoseconds) on the nodes."""
MAX_NAME_LENGTH = 128
"""Most characters of ``mission.name`` (it is part of the bag folder's name)."""
RESHAPE_DT = 0.05
"""[s] sampling step of a reshape leg's transition check."""
MAX_RESHAPE_SAMPLES = 12_000
"""Most times the check of one reshape leg samples (its duration / 0.05 s: 600 s)."""
INTERACTIVE_PLAN = 'interactive'
"""``plan: interactive``: the formation waits on the ground for goals (the station's actions)."""


# --------------------------------------------------------------------------
# How a refusal reads: markers beside the types
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class Says:
    """The refusal of a field: ``template`` with ``{value}`` (a short repr of what was
    found) and ``{type}`` (its type: int, str, list, dict, null ...).  With ``whole``
    a refusal of any part (a vector's entry) is the field's, with the whole value."""

    template: str
    whole: bool = False


@dataclass(frozen=True)
class SaysNumber:
    """The refusal of a number, worded from its bounds (``Gt``, ``Ge``, ``Le`` beside
    it): ``expected a finite number > 0, found str '2.0'``, ``expected at most 600 s,
    found 900``; ``unit`` follows the upper bound."""

    unit: str = ''


@dataclass(frozen=True)
class SaysTag:
    """A discriminated union told apart by ``key`` (legs by phase, faults by kind) and
    the refusal of an entry that is none of its members: ``noun`` is one entry (``a
    leg``), ``needs`` says that the key is required, ``what`` names the key's values
    (``a leg phase``), ``tags`` are those values.

    It is also the union's discriminator (``Discriminator(PHASE)``, its members tagged
    with ``Tag``): the tag of a mapping whose ``key`` is a word, else None (no tag).
    With the key itself as discriminator, pydantic would put the repr of a tag that is
    no word into its error, of any size (a YAML alias bomb has 10^9 entries)."""

    key: str
    noun: str
    needs: str
    what: str
    tags: tuple[str, ...]

    def __call__(self, value: Any) -> str | None:
        tag = value.get(self.key) if isinstance(value, dict) else None
        return tag if isinstance(tag, str) else None

    @property
    def __name__(self) -> str:  # pydantic names a callable discriminator by it
        return f'{self.key}_tag'


def _expects(what: str, typed: bool = True) -> Says:
    return Says(f'expected {what}, found ' + ('{type} {value}' if typed else '{value}'))


def _list_of(what: str, nonempty: bool = True) -> Says:
    return _expects(f'a {"non-empty " * nonempty}list of {what}')


def _one_of(what: str, words: tuple[str, ...]) -> Says:
    return Says(f'expected {what}: one of {", ".join(words)}; found {{value}}')


def _number_id(what: str) -> Says:
    return _expects(f"{what} (an integer >= 1 and <= {MAX_ID}, the messages' uint32)")


# --------------------------------------------------------------------------
# Value types
# --------------------------------------------------------------------------

Number = Annotated[float, SaysNumber()]
Positive = Annotated[float, Gt(0), SaysNumber()]
NonNegative = Annotated[float, Ge(0), SaysNumber()]
Length = Annotated[float, Gt(0), Le(MAX_LENGTH), SaysNumber(' m')]
"""[m] a length > 0 of at most :data:`MAX_LENGTH`."""
Margin = Annotated[float, Ge(0), Le(MAX_LENGTH), SaysNumber(' m')]
Coordinate = Annotated[float, Ge(-MAX_LENGTH), Le(MAX_LENGTH)]
Position = Annotated[list[Coordinate], MinLen(3), MaxLen(3), Says(
    f'expected 3 finite numbers within +-{MAX_LENGTH:g} m, found {{value}}', whole=True)]
"""[m; world] a position or offset: [x, y, z] within +-:data:`MAX_LENGTH`."""
Vector = Annotated[list[float], MinLen(3), MaxLen(3),
                   Says('expected 3 finite numbers, found {value}', whole=True)]
Interval = Annotated[list[Coordinate], MinLen(2), MaxLen(2), Says(
    f'expected [min, max], two finite numbers within +-{MAX_LENGTH:g} m with min < max, '
    f'found {{value}}', whole=True)]
QuadcopterId = Annotated[int, Ge(1), Le(MAX_ID), _number_id('a quadcopter number')]
FormationId = Annotated[int, Ge(1), Le(MAX_ID), _number_id('a formation number')]
Name = Annotated[str, StringConstraints(pattern=MISSION_NAME_PATTERN.pattern,
                                        max_length=MAX_NAME_LENGTH), _expects(
    f'a name of at most {MAX_NAME_LENGTH} letters, digits, _ . - (not starting with . or -)',
    typed=False)]


class FileMapping(BaseModel):
    """A mapping of a mission file: exactly its keys, values of their strict types,
    finite numbers.  ``what`` names it in a refusal (``unknown key 'x' in a track leg``).
    The validators are built when the first mission is loaded (``defer_build``): a
    process that imports the package and loads none does not pay for them."""

    model_config = ConfigDict(extra='forbid', strict=True, allow_inf_nan=False,
                              defer_build=True)
    what: ClassVar[str]


# --------------------------------------------------------------------------
# The header, formations and agents
# --------------------------------------------------------------------------

class MissionHeader(FileMapping):
    """The mission's name and separation limits."""

    what = 'the mission header'
    name: Name = Field(
        description='Used in bag folder names: letters, digits, _ . -; not starting with . or -.')
    min_separation: Length = Field(
        description='[m] least distance between any two commanded slots, of any formations.')
    min_altitude_separation: Length = Field(
        description='[m] least vertical gap between two formations whose footprints overlap.')
    footprint_margin: Margin = Field(
        description="[m] margin around each formation's slot hull when testing horizontal "
                    'overlap.')
    max_speed: Positive = Field(
        default=DEFAULT_MAX_SPEED, description='[m/s] bound on the peak VL speed of every leg.')
    min_sweep_period: Positive = Field(
        default=DEFAULT_MIN_SWEEP_PERIOD,
        description='[s] least sweep period (the closed-loop bandwidth).')
    sample_dt: Positive = Field(
        default=DEFAULT_SAMPLE_DT,
        description='[s] step of the mission-time grid of the plan checks.')


class Agent(FileMapping):
    """One quadcopter of a formation."""

    what = 'an agent'
    id: QuadcopterId = Field(description='Global quadcopter number, unique across all formations.')
    offset: Position = Field(
        description='[m; world] slot relative to the virtual leader; it does not rotate with yaw.')
    initial_position: Position = Field(
        description='[m; world] where the quadcopter starts (on the ground: z = 0).')


Neighbours = Annotated[list[Annotated[int, _expects(
    'a neighbour: a quadcopter number of the formation')]], _list_of('neighbours', False)]
RelayGraph = Annotated[
    dict[Annotated[int, _expects('a key that is a quadcopter number of the formation')],
         Neighbours], _expects('a mapping quadcopter -> list of neighbours')]


# --------------------------------------------------------------------------
# The plan: legs told apart by their phase
# --------------------------------------------------------------------------

class JoinLeg(FileMapping):
    """Holds plan.start while the agents take off and form the geometry (first leg only)."""

    what = 'a join leg'
    phase: Literal[Phase.JOIN]
    duration: Positive = Field(description='[s] how long the virtual leader holds the start.')


class TrackLeg(FileMapping):
    """A straight line to `to` (speed ramps at both ends with feedforward: true)."""

    what = 'a track leg'
    phase: Literal[Phase.TRACK]
    to: Position = Field(description='[m; world] where the leg ends.')
    speed: Positive = Field(description='[m/s] mean speed: the leg lasts |to - start| / speed.')


class SweepLeg(FileMapping):
    """A straight line to `to` plus amplitude sin(2 pi t / period) to its left; it must
    last a whole number of half periods."""

    what = 'a sweep leg'
    phase: Literal[Phase.SWEEP]
    to: Position = Field(
        description='[m; world] where the leg ends (not straight above or below its start).')
    speed: Positive = Field(description='[m/s] speed along the line.')
    amplitude: Length = Field(description='[m] of the sideways sinusoid.')
    period: Positive = Field(
        description='[s] of the sideways sinusoid, at least mission.min_sweep_period.')


class HoverLeg(FileMapping):
    """Holds the point the previous leg ended at."""

    what = 'a hover leg'
    phase: Literal[Phase.HOVER]
    duration: Positive = Field(description='[s] how long the virtual leader holds.')


NamedShape = Literal[SlotShape.TRIANGLE, SlotShape.PARALLELOGRAM, SlotShape.LINE,
                     SlotShape.POLYGON, SlotShape.GRID]
NAMED_SHAPES: tuple[str, ...] = get_args(NamedShape)
"""The shapes a reshape leg may name (:data:`~.reshape.NAMED_SHAPES`)."""


class ReshapeLeg(FileMapping):
    """Holds the point while the slots fly into a new shape: either shape with spacing,
    or offsets (one per agent)."""

    what = 'a reshape leg'
    phase: Literal[Phase.RESHAPE]
    duration: Annotated[float, Gt(0), Le(MAX_RESHAPE_SAMPLES * RESHAPE_DT), SaysNumber(
        f' s (the transition check samples a reshape every {RESHAPE_DT:g} s)')] = Field(
        description='[s] of the transition, at most 600 s.')
    shape: Annotated[NamedShape, _one_of('a shape', NAMED_SHAPES)] | None = Field(
        default=None, description='A named shape, centred on the virtual leader at z = 0.')
    spacing: Length | None = Field(default=None, description='[m] side of the named shape.')
    offsets: Annotated[list[Position], _list_of('offsets', False)] | None = Field(
        default=None,
        description='[m; world] the new offsets, one per agent in the order of agents.')


PHASE = SaysTag('phase', 'a leg', 'every leg needs a phase', 'a leg phase', FLIGHT_PHASES)
LegEntry = Annotated[
    Annotated[JoinLeg, Tag(Phase.JOIN)] | Annotated[TrackLeg, Tag(Phase.TRACK)]
    | Annotated[SweepLeg, Tag(Phase.SWEEP)] | Annotated[HoverLeg, Tag(Phase.HOVER)]
    | Annotated[ReshapeLeg, Tag(Phase.RESHAPE)], Discriminator(PHASE), PHASE]


class Plan(FileMapping):
    """The mission planner's plan: the legs flown one after the other from t = 0."""

    what = 'a plan'
    start: Position = Field(description='[m; world] virtual-leader position during the join.')
    yaw: Number = Field(description='[rad] virtual-leader yaw for the whole plan.')
    legs: Annotated[list[LegEntry], MinLen(1), _list_of('legs')] = Field(
        description='The legs; the first is a join.')
    repeat: Annotated[int, Ge(1), _expects(
        'how many times the legs after the join are flown (an integer >= 1)')] = Field(
        default=1,
        description='How many times the legs after the join are flown; they must end at start.')


SchemeWord = Literal[Scheme.SERVO, Scheme.MODEL_FOLLOWING]
"""Every :class:`~qf_core.vocabulary.Scheme` (a literal, not the enum: pydantic's lax
enum check would let ``Enum`` repr a value it refuses, of any size)."""


def _plan_tag(value: Any) -> str:
    return INTERACTIVE_PLAN if isinstance(value, str) else 'plan'


Interactive = Annotated[Literal['interactive'], Tag(INTERACTIVE_PLAN), _expects(
    f'a plan (start, yaw, legs) or {INTERACTIVE_PLAN!r}', typed=False)]


class Formation(FileMapping):
    """One formation: its scheme, its quadcopters and its plan."""

    what = 'a formation'
    id: FormationId = Field(description='Formation number, unique across the formations.')
    scheme: Annotated[SchemeWord, _one_of('a control scheme', tuple(Scheme))] = Field(
        description='LQR PI servomechanism or explicit model following.')
    mass: Positive = Field(description='[kg] mass of each quadcopter.')
    agents: Annotated[list[Agent], MinLen(1), _list_of('agents')] = Field(
        description="The quadcopters; a reshape leg's offsets come in this order.")
    relay_graph: RelayGraph | None = Field(
        default=None,
        description="Which neighbours' relays each agent accepts, in order of preference.")
    feedforward: Annotated[bool, _expects('true or false', typed=False)] = Field(
        default=True,
        description="Commands carry the VL's velocity and acceleration; false flies the paper's "
                    'law.')
    leader_blend: NonNegative = Field(
        default=DEFAULT_LEADER_BLEND,
        description='[s] speed-ramp time at each end of every track leg; only with feedforward: '
                    'true.')
    plan: Annotated[Annotated[Plan, Tag('plan')] | Interactive, Discriminator(_plan_tag)] = Field(
        description="The legs to fly, or 'interactive': the formation waits for goals.")


# --------------------------------------------------------------------------
# Faults: told apart by their kind, kills by their target
# --------------------------------------------------------------------------

class _Fault(FileMapping):
    at: NonNegative = Field(
        description='[s] mission time the fault is injected, within the mission.')


class CutUplink(_Fault):
    """The ground-station -> agent uplink of agent is cut."""

    what = 'a cut_uplink fault'
    kind: Literal[FaultKind.CUT_UPLINK]
    agent: QuadcopterId = Field(description='The quadcopter whose uplink is cut.')
    duration: Annotated[float, Gt(0), Le(MAX_MISSION_TIME), SaysNumber(' s')] | None = Field(
        default=None, description='[s] how long; without it, until the end of the run.')


class CutRelay(_Fault):
    """Relays from agent `from` to agent `to` are cut."""

    what = 'a cut_relay fault'
    kind: Literal[FaultKind.CUT_RELAY]
    from_: QuadcopterId = Field(alias='from', description='The quadcopter whose relays are cut.')
    to: QuadcopterId = Field(description='The quadcopter that no longer hears them.')
    duration: Annotated[float, Gt(0), Le(MAX_MISSION_TIME), SaysNumber(' s')] | None = Field(
        default=None, description='[s] how long; without it, until the end of the run.')


class StopStation(_Fault):
    """The ground station of formation stops; the peer station takes over."""

    what = 'a stop_station fault'
    kind: Literal[FaultKind.STOP_STATION]
    formation: FormationId = Field(description='The formation whose station stops.')


class RestartStation(_Fault):
    """The ground station of formation restarts and takes its formation back."""

    what = 'a restart_station fault'
    kind: Literal[FaultKind.RESTART_STATION]
    formation: FormationId = Field(
        description='The formation whose station restarts (stopped before).')


class _Kill(_Fault):
    kind: Literal[FaultKind.KILL]
    restart_after: Positive | None = Field(
        default=None,
        description='[s] the process is started again this long after; without it, it stays '
                    'dead.')


class KillAgent(_Kill):
    """The process of the agent node of quadcopter agent is killed (kill -9)."""

    what = 'a kill of the agent'
    target: Literal[KillTarget.AGENT]
    agent: QuadcopterId = Field(description='The quadcopter whose agent is killed.')


class KillPlant(_Kill):
    """The process of the plant node of quadcopter agent is killed (kill -9)."""

    what = 'a kill of the plant'
    target: Literal[KillTarget.PLANT]
    agent: QuadcopterId = Field(description='The quadcopter whose plant is killed.')


class KillStation(_Kill):
    """The process of the ground station of formation is killed (kill -9)."""

    what = 'a kill of the station'
    target: Literal[KillTarget.STATION]
    formation: FormationId = Field(description='The formation whose station is killed.')


class KillRecorder(_Kill):
    """The recorder is killed (kill -9); restarted, it records the next split of the bag."""

    what = 'a kill of the recorder'
    target: Literal[KillTarget.RECORDER]


TARGET = SaysTag('target', 'a kill', 'a kill needs a target', 'a kill target',
                 tuple(KillTarget))
Kill = Annotated[
    Annotated[KillAgent, Tag(KillTarget.AGENT)] | Annotated[KillPlant, Tag(KillTarget.PLANT)]
    | Annotated[KillStation, Tag(KillTarget.STATION)]
    | Annotated[KillRecorder, Tag(KillTarget.RECORDER)], Discriminator(TARGET), TARGET]
KIND = SaysTag('kind', 'a fault', 'every fault needs a kind', 'a fault kind', tuple(FaultKind))
FaultEntry = Annotated[
    Annotated[CutUplink, Tag(FaultKind.CUT_UPLINK)] | Annotated[CutRelay, Tag(FaultKind.CUT_RELAY)]
    | Annotated[StopStation, Tag(FaultKind.STOP_STATION)]
    | Annotated[RestartStation, Tag(FaultKind.RESTART_STATION)]
    | Annotated[Kill, Tag(FaultKind.KILL)], Discriminator(KIND), KIND]


# --------------------------------------------------------------------------
# The geofence, the disturbance and the document
# --------------------------------------------------------------------------

class Box(FileMapping):
    """[m; world] an axis-aligned box."""

    what = 'a box'
    x: Interval = Field(description='[m] [min, max] in x (east).')
    y: Interval = Field(description='[m] [min, max] in y (north).')


class Cylinder(FileMapping):
    """[m; world] a vertical cylinder."""

    what = 'a cylinder'
    centre: Annotated[list[Coordinate], MinLen(2), MaxLen(2), Says(
        f'expected 2 finite numbers [x, y] within +-{MAX_LENGTH:g} m, found {{value}}',
        whole=True)] = Field(
        description='[m] [x, y] of the axis.')
    radius: Length = Field(description='[m]')


class Geofence(FileMapping):
    """The volume every slot must stay in: exactly one of box or cylinder, up to ceiling."""

    what = 'the geofence'
    box: Box | None = None
    cylinder: Cylinder | None = None
    ceiling: Length = Field(description='[m; world z] highest allowed height.')


_CALM = DisturbanceConfig()


class OdometryNoise(FileMapping):
    """Standard deviations of white noise on the published odometry."""

    what = 'the odometry noise'
    position: NonNegative = Field(default=_CALM.noise_position, description='[m]')
    velocity: NonNegative = Field(default=_CALM.noise_velocity, description='[m/s]')


class Disturbance(FileMapping):
    """Wind, gusts and odometry noise of the simulated plants."""

    what = 'the disturbance'
    wind: Vector = Field(default=list(_CALM.wind), description='[m/s; world ENU] steady wind.')
    gust_intensity: NonNegative = Field(
        default=_CALM.gust_intensity,
        description='[m/s] Dryden W20 (light 7.7, moderate 15.4, severe 23.1); 0: no gusts.')
    turbulence_altitude: Positive = Field(
        default=_CALM.turbulence_altitude, description='[m] altitude of the Dryden scale lengths.')
    drag_coefficient: Positive = Field(
        default=_CALM.drag_coefficient,
        description='[kg/s] c_d of the wind force F = c_d (w - v).')
    odometry_noise: OdometryNoise = Field(
        default=OdometryNoise(), description='Standard deviations of white noise on the odometry.')
    seed: Annotated[int, Ge(0), Lt(2**31), _expects('an integer in [0, 2^31)', False)] = Field(
        default=0,
        description='Seed of the gusts and the noise; each plant adds its quadcopter number.')


class MissionFile(FileMapping):
    """A qf mission file (docs/mission-format.md): the formations to fly, and the faults,
    geofence and disturbance of the run."""

    model_config = ConfigDict(title='qf mission file')
    what = 'a mission document'
    mission: MissionHeader = Field(description='Name and separation limits.')
    formations: Annotated[list[Formation], MinLen(1), _list_of('formations')] = Field(
        description='One or more formations, flown at the same time from t = 0.')
    faults: Annotated[list[FaultEntry], _list_of('faults', False)] | None = Field(
        default=None, description='Injected faults (failover runs), in any order.')
    geofence: Geofence | None = Field(
        default=None,
        description='The volume every slot must stay in; without it nothing is fenced.')
    disturbance: Disturbance | None = Field(
        default=None,
        description='What the simulated plants fly in; without it calm air and exact odometry.')


# --------------------------------------------------------------------------
# JSON Schema
# --------------------------------------------------------------------------

SCHEMA_DIALECT = 'https://json-schema.org/draft/2020-12/schema'


class _SchemaOfTheFile(GenerateJsonSchema):
    """pydantic's JSON Schema without the titles it makes of field names ("Min
    Separation"; the descriptions say more) and without OpenAPI's ``discriminator``
    (no JSON Schema keyword: the ``oneOf`` of mappings with a ``const`` phase or kind
    is the same rule)."""

    def field_title_should_be_set(self, schema: Any) -> bool:
        return False

    def tagged_union_schema(self, schema: core_schema.TaggedUnionSchema) -> JsonSchemaValue:
        generated = super().tagged_union_schema(schema)
        generated.pop('discriminator', None)
        return generated


def json_schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of a mission file, as the models export it."""
    return {'$schema': SCHEMA_DIALECT,
            **MissionFile.model_json_schema(schema_generator=_SchemaOfTheFile)}


def json_schema_text() -> str:
    """:func:`json_schema` as ``docs/mission.schema.json`` holds it."""
    return json.dumps(json_schema(), indent=2, ensure_ascii=False) + '\n'
