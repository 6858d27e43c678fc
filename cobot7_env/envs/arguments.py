"""The environments' keyword arguments, each defined once: name, default, type and meaning.

Every cobot7 env takes flat keyword arguments, as Gymnasium users and JSON env specs pass them
(``gym.make("cobot7/Reach-v0", control="task", payload_mass=2.0)``). The arm, mismatch, plant and
render arguments are every env's: :data:`HEAD` and :data:`TAIL` define them here, their defaults
read from their homes (:class:`~cobot7_env.envs.arm.ArmConfig`,
:class:`~cobot7_env.envs.mismatch.PlantMismatch`, the env's constants). An env adds its task's own
(the reward weights, whose defaults are the task's, and e.g. Track's ``path``) as
:class:`Argument` s, lays all of them out in one :class:`Arguments` and decorates its
``__init__(self, values)`` with :func:`takes`: the decorated ``__init__`` has the flat signature
(``inspect.signature``, ``help()`` and ``gym.make`` see it) and hands the bound values, defaults
applied, to the body, which builds the arm with :func:`arm` and the task; ``_doc.with_arguments``
writes the docstring's Arguments table from the same layout.

An argument reaches its dataclass through its ``home``: :func:`arm` gives ArmConfig every argument
whose home is ArmConfig and PlantMismatch every one whose home is PlantMismatch (a field of the same
name, checked when the argument is defined).
"""

from __future__ import annotations

import dataclasses
import inspect
import os
from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import Cobot7TypeError, Cobot7ValueError
from ..model.params import Model
from ..plants.base import BUILTIN, listing, plant_factory
from ..plants.cameras import CAMERAS, DEFAULT_CAMERAS, DEFAULT_IMAGE_SIZE, DEFAULT_OBS_MODE
from ..tasks.base import check_weight
from . import _checks
from .arm import DEFAULT_PLANT, Arm, ArmConfig, check_plant
from .core import DEFAULT_HEIGHT, DEFAULT_WIDTH, check_display
from .mismatch import PlantMismatch


@dataclasses.dataclass(frozen=True)
class Argument:
    """One keyword argument of an environment.

    Attributes:
        name: the keyword.  default: its default value.  help: its row in the docstring's
        Arguments table.  annotation: its type as the signature shows it (``"float"``), or None.
        home: the dataclass (ArmConfig, PlantMismatch) whose field ``name`` it fills, or None (the
        env's body reads it from the values).
    """

    name: str
    default: Any
    help: str
    annotation: str | None = None
    home: type | None = None

    def parameter(self) -> inspect.Parameter:
        return inspect.Parameter(
            self.name,
            inspect.Parameter.POSITIONAL_OR_KEYWORD,
            default=self.default,
            annotation=inspect.Parameter.empty if self.annotation is None else self.annotation,
        )


def field(home: type, name: str, annotation: str, meaning: str) -> Argument:
    """The argument that fills field ``name`` of the dataclass ``home``, with that field's default."""
    fields = {f.name: f for f in dataclasses.fields(home)}
    if name not in fields:
        raise Cobot7ValueError(f"argument {name!r}: {home.__name__} has no such field; expected one of {list(fields)}")
    return Argument(name, fields[name].default, meaning, annotation, home)


def _arm(name: str, annotation: str, meaning: str) -> Argument:
    return field(ArmConfig, name, annotation, meaning)


def _mismatch(name: str, annotation: str, meaning: str) -> Argument:
    return field(PlantMismatch, name, annotation, meaning)


#: The shared arguments every env starts with (after any of its task's leading ones).
HEAD: tuple[Argument, ...] = (
    _arm("control", "str", 'action interface: "torque", "residual" or "task" (see Action Space)'),
    _arm("action_rate_hz", "float", "env steps per second; 1000 / action_rate_hz physics ticks per step must be whole"),
    Argument(
        "render_mode",
        None,
        'None, "rgb_array" (headless: the plant\'s renderer, or a render-only PyBullet scene) or "human" '
        "(PyBullet GUI, needs a display and the pybullet plant)",
        "str | None",
    ),
)

#: The shared arguments after the task's own (the task's newest ones may follow them).
TAIL: tuple[Argument, ...] = (
    _arm(
        "residual_fraction",
        "float | tuple[float, ...]",
        "residual mode: action 1 adds this fraction of tau_max (one number, or 7: one per joint, 0 for none)",
    ),
    _arm("max_linear_speed", "float", "task mode: action 1 commands this end-effector speed per axis, m/s"),
    _arm("max_angular_speed", "float", "task mode: action 1 commands this Z-Y-X angle rate, rad/s"),
    _mismatch(
        "payload_mass", "float", "unknown point mass at the end effector, kg (the controller keeps the nominal model)"
    ),
    _mismatch("payload_offset", "tuple", "its position (x, y, z) in frame 7, m"),
    _mismatch(
        "joint_friction",
        "float | tuple",
        "viscous joint friction b, scalar or 7 values, N m s/rad (unknown to the controller)",
    ),
    _mismatch("torque_noise_std", "float", "Gaussian motor-torque noise per tick, std as a fraction of tau_max"),
    _mismatch("obs_noise_std", "float", "Gaussian noise on the observed joint positions (rad) and velocities (rad/s)"),
    _mismatch(
        "randomize",
        "dict | None",
        "{key: (low, high)} drawn uniformly per reset for any of payload_mass, payload_offset, "
        "joint_friction, torque_noise_std, obs_noise_std, torque_delay_ticks (a whole number), "
        "joint_speed_limit; and nominal_probability: p, the probability of an episode on the nominal plant",
    ),
    Argument("width", DEFAULT_WIDTH, "rgb_array frame width, pixels", "int"),
    Argument("height", DEFAULT_HEIGHT, "rgb_array frame height, pixels", "int"),
    Argument(
        "model",
        None,
        "nominal cobot7_env.Model or a model file's path (Model.load; JSON-able); None: the default robot",
    ),
    Argument(
        "plant",
        DEFAULT_PLANT,
        f"physics engine: {listing([p.name for p in BUILTIN], quote=True)}, any name of "
        'cobot7_env.plants.base.plant_names(); render_mode="human" needs "pybullet"',
        "str",
    ),
    _arm(
        "joint_limits",
        "str",
        '"terminate": a joint beyond its limit ends the episode; "enforce": the plant\'s limit '
        "stops hold the joints, each joint on a stop costs reward_limit_contact and the episode "
        "goes on (see Episode End)",
    ),
)

#: The shared arguments added after the task's newest ones (:class:`Arguments` appends them), so
#: that every argument before them keeps its position, a task written before them included.
NEWEST: tuple[Argument, ...] = (
    _mismatch(
        "torque_delay_ticks",
        "int",
        "the motor torque reaches the joints this many physics ticks late (0 .. 10; randomizable)",
    ),
    _mismatch(
        "joint_speed_limit",
        "float | tuple",
        "the plant's hard joint-speed limit, rad/s, scalar or 7 values (inf: none; randomizable)",
    ),
    Argument(
        "obs_mode",
        DEFAULT_OBS_MODE,
        '"state" (the joint-state observation), "rgb", "rgbd" (camera images, depth as a 4th uint8 '
        'channel) or "state+rgb" (both): see Observation Space and docs/cameras.md',
        "str",
    ),
    Argument(
        "cameras",
        DEFAULT_CAMERAS,
        f"the cameras of an image obs_mode, by name: any of {list(CAMERAS)}, one observation key each",
        "tuple",
    ),
    Argument("image_size", DEFAULT_IMAGE_SIZE, "camera image side, pixels, or (height, width)", "int | tuple"),
    _arm(
        "nominal_drives",
        "bool",
        "whether the controllers' and the expert's nominal model knows the model's drive trains "
        "([drives], docs/model.md#drives); False: a realistic mismatch, the plant keeps them",
    ),
)

#: Every shared argument; an env's Arguments must hold those of HEAD and TAIL (NEWEST's are appended).
SHARED = HEAD + TAIL + NEWEST


class Arguments:
    """An env's arguments in signature order: ``Arguments(task_lead, HEAD, task_own, TAIL,
    task_newest)``, each group a sequence of :class:`Argument` (every shared one included, each
    name once), then those of :data:`NEWEST` it lacks. ``signature`` is its ``__init__``'s
    (``self`` first)."""

    def __init__(self, *groups: Sequence[Argument]):
        given = tuple(a for group in groups for a in group)
        self.arguments = given + tuple(a for a in NEWEST if a.name not in {g.name for g in given})
        names = [a.name for a in self.arguments]
        if dup := sorted({n for n in names if names.count(n) > 1}):
            raise Cobot7ValueError(f"Arguments: {dup} given more than once")
        if missing := [a.name for a in HEAD + TAIL if a not in self.arguments]:
            raise Cobot7ValueError(f"Arguments: missing the shared arguments {missing} (arguments.HEAD, .TAIL)")
        self.signature = inspect.Signature(
            [inspect.Parameter("self", inspect.Parameter.POSITIONAL_OR_KEYWORD)]
            + [a.parameter() for a in self.arguments]
        )

    def bind(self, env, args: tuple, kwargs: dict, function: str = "__init__") -> dict:
        """``{name: value}`` of every argument, defaults applied, as a call of ``__init__`` binds
        them (a TypeError like Python's, naming ``function``, for an unknown or doubled keyword, or
        too many positionals)."""
        try:
            bound = self.signature.bind(env, *args, **kwargs)
        except TypeError as exc:
            raise TypeError(f"{function}() {exc}") from None
        bound.apply_defaults()
        values = dict(bound.arguments)
        del values["self"]
        return values


def takes(arguments: Arguments):
    """Decorator of an env's ``__init__(self, values)``: the ``__init__`` with the flat keyword
    arguments of ``arguments`` (its ``__signature__``), calling the body with their values."""

    def decorate(body):
        def __init__(self, *args, **kwargs):
            body(self, arguments.bind(self, args, kwargs, body.__qualname__))

        __init__.__signature__ = arguments.signature  # inspect reads it
        __init__.__qualname__, __init__.__module__ = body.__qualname__, body.__module__
        return __init__

    return decorate


def reward_weights(cls: type, meanings: Mapping[str, str]) -> dict[str, Argument]:
    """``{term: Argument}``: a ``reward_<term>_weight`` argument per field of the reward-weights
    dataclass ``cls``, its default the task's, ``meanings`` theirs (one per field)."""
    defaults = cls()
    terms = [f.name for f in dataclasses.fields(cls)]
    if sorted(meanings) != sorted(terms):
        raise Cobot7ValueError(
            f"reward_weights({cls.__name__}): expected the meaning of each of {terms}, got {sorted(meanings)}"
        )
    return {t: Argument(f"reward_{t}_weight", getattr(defaults, t), meanings[t], "float") for t in terms}


def weights_of(cls: type, values: Mapping):
    """The reward-weights dataclass ``cls`` from the values of its ``reward_<term>_weight``
    arguments (finite real numbers of at most MAX_REWARD_WEIGHT in size, each named in its error)."""
    return cls(
        **{
            f.name: check_weight(f"reward_{f.name}_weight", values[f"reward_{f.name}_weight"])
            for f in dataclasses.fields(cls)
        }
    )


def model(values: Mapping) -> Model:
    """``model``: None (the paper's, ``Model.default()``), a :class:`~cobot7_env.model.params.Model`
    or a model file's path (``Model.load``: a string keeps an env spec JSON-able)."""
    value = values["model"]
    if value is None:
        return Model.default()
    path = isinstance(value, (str, os.PathLike))
    if path and os.path.isfile(value):
        return Model.load(os.fspath(value))
    if not isinstance(value, Model):
        raise Cobot7TypeError(
            f"model: expected None, a cobot7_env.model.Model (e.g. Model.default()) or a model file's path"
            f"{' (no such file)' if path else ''}, "
            f"got {_checks.short_repr(value)} ({type(value).__name__})"
        )
    return value


def arm(model: Model, values: Mapping) -> Arm:
    """The arm the shared arguments describe: ArmConfig and PlantMismatch from the arguments whose
    home they are, ``plant`` the engine. ``render_mode="human"`` needs a plant with a GUI (a
    factory taking ``gui``: PyBullet's), checked here; every plant draws rgb_array frames."""

    def home(cls) -> dict:
        return {a.name: values[a.name] for a in SHARED if a.home is cls}

    plant, render_mode = check_plant(values["plant"]), values["render_mode"]
    if render_mode == "human" and not _takes_gui(plant):
        raise Cobot7ValueError(
            f"render_mode='human' needs a plant with a GUI (e.g. 'pybullet'), got plant {plant!r}; "
            f"expected render_mode None or 'rgb_array' (every plant draws those)"
        )
    return Arm(
        model,
        config=ArmConfig(**home(ArmConfig)),
        mismatch=PlantMismatch(**home(PlantMismatch)),
        plant=plant,
        plant_options={"gui": True} if check_display(render_mode) else None,
    )


def _takes_gui(plant: str) -> bool:
    try:
        return "gui" in inspect.signature(plant_factory(plant)).parameters
    except (TypeError, ValueError):  # no signature to read: let the factory decide
        return True


def render(values: Mapping) -> dict:
    """The render and observation arguments of ``Cobot7Env.__init__``: ``render_mode``,
    ``width``, ``height``, ``obs_mode``, ``cameras``, ``image_size``."""
    return {name: values[name] for name in ("render_mode", "width", "height", "obs_mode", "cameras", "image_size")}
