"""A run's settings, each declared once with its type, default, check and place in a checkpoint.

``RunConfig`` is what a run computes: with the strategy and the env, it fixes every number of the
run. ``Execution`` is how it is executed (backend, workers, engine, timeouts): it never changes a
result, is not saved, and is given again when a run is resumed. ``Trainer``'s keyword arguments
(and their checks), the settings its checkpoint keeps and the YAML config's top-level keys are all
read from these two declarations, so a new setting is one field here plus the code that uses it.
"""

import dataclasses
import inspect
import typing
from collections.abc import Callable

from evoes.util import validation
from evoes.backends import DEFAULT_CONNECT_TIMEOUT, DEFAULT_WORKER_TIMEOUT, Backend, check_backend
from evoes.backends.ray_session import check_address
from evoes.engines import check_engine


def setting(
    default,
    check=None,
    *,
    saved: tuple[str, ...] | None = None,
    resolved: bool = False,
    named: bool = False,
    doc: str = "",
):
    """A declared setting: ``check(name, value)`` returns the normalised value or raises;
    ``saved`` is its place in ``Trainer.state_dict()`` (None: not kept); ``resolved`` settings
    are saved as the run resolved them, never None; ``named`` ones are objects that a checkpoint
    keeps by registered name (or as a mapping) and checks as such; ``doc`` is what ``help(Trainer)``
    says it means."""
    return dataclasses.field(
        default=default, metadata={"check": check, "saved": saved, "resolved": resolved, "named": named, "doc": doc}
    )


def _optional(check):
    return lambda name, value: validation.optional(check, name, value)


def _behavior(name, value):
    return None if value is None else validation.callable_or_name(name, value, "a behaviour name")


def _flag(name, value):
    """True or False; None (a checkpoint saved before the setting existed) is False."""
    return False if value is None else validation.boolean(name, value)


def _env_kwargs(name, value):
    value = validation.optional(validation.mapping, name, value)
    for key in value or ():
        if not isinstance(key, str):
            raise TypeError(f"{name} keys must be argument names (str), got {key!r} ({type(key).__name__})")
    return value


class _Declared:
    """Each field's declared check applied at construction, in declaration order."""

    def __post_init__(self):
        for field in dataclasses.fields(self):
            check = field.metadata["check"]
            if check is not None:
                object.__setattr__(self, field.name, check(field.name, getattr(self, field.name)))


@dataclasses.dataclass(frozen=True)
class RunConfig(_Declared):
    """What a run computes, apart from its strategy and env.

    ``policy`` is ``"mlp"``, ``"linear"``, ``"constant"``, a ``Policy`` or a factory of
    (observation_space, action_space); ``behavior`` a registered name or a callable of an
    ``Episode``. Both default to the env's preset, else an MLP and the final observation.
    ``init_params`` (flat) sets the initial mean; ``init_from`` (a trained ``Trainer`` or its
    checkpoint path) starts from that population's mean, policy and observation statistics, for
    fast adaptation with a new objective or for ``GMMSplit``. ``horizon`` caps episodes (default:
    the preset's); ``env_kwargs`` go to ``gymnasium.make``. Observations are normalised by running
    statistics fed by a share ``obs_probability`` of the samples, clipped at ``obs_clip``
    standard deviations. Workers roll out fixed blocks of ``block_size`` samples (default:
    ``evoes.rollouts.messages.default_block_size`` of the population), perturbed from a shared noise table of
    ``noise_table_size`` values (default: ``evoes.search.noise_table.table_size``). With
    ``deterministic_resets``, every episode is reset with the run's ``seed``, so every episode starts
    from the same state (the authors' code's ``--env-deterministic``); by default each mirrored pair
    draws its own reset.
    """

    policy: typing.Any = setting(
        None,
        saved=("policy",),
        resolved=True,
        named=True,
        doc='"mlp", "linear", "constant", a Policy or a factory of the spaces (default: the preset\'s, else an MLP)',
    )
    behavior: str | Callable | None = setting(
        None,
        _behavior,
        saved=("behavior",),
        resolved=True,
        named=True,
        doc="the BC: a registered name or a function of an Episode (default: the preset's, else final_obs)",
    )
    seed: int = setting(
        0, validation.non_negative_int, saved=("seed",), doc="fixes every draw of the run: the same seed, the same run"
    )
    init_params: typing.Any = setting(
        None, doc="the initial mean, flat (one row per component for a GMM); default: the policy's initialisation"
    )
    init_from: typing.Any = setting(
        None, doc="a trained Trainer or its checkpoint: start from its mean, policy and observation statistics"
    )
    horizon: int | None = setting(
        None,
        _optional(validation.positive_int),
        saved=("horizon",),
        doc="the most steps of an episode (default: the preset's, else the env's own limit)",
    )
    env_kwargs: dict | None = setting(
        None,
        _env_kwargs,
        saved=("env_kwargs",),
        resolved=True,
        named=True,
        doc="keyword arguments for gymnasium.make(env)",
    )
    obs_probability: float = setting(
        0.01,
        validation.probability,
        saved=("observation", "probability"),
        doc="the share of episodes whose observations feed the running statistics",
    )
    obs_clip: float = setting(
        5.0,
        validation.finite_positive,
        saved=("observation", "clip"),
        doc="normalised observations are clipped to this many standard deviations",
    )
    noise_table_size: int | None = setting(
        None,
        _optional(validation.positive_int),
        saved=("noise", "size"),
        resolved=True,
        doc="values in the shared noise table perturbations are read from",
    )
    block_size: int | None = setting(
        None,
        _optional(validation.positive_int),
        saved=("block_size",),
        resolved=True,
        doc="samples in one block of episodes, the unit a worker runs",
    )
    deterministic_resets: bool = setting(
        False,
        _flag,
        saved=("deterministic_resets",),
        doc="reset every episode with the run's seed, as the authors' --env-deterministic",
    )

    def state(self) -> dict:
        """The saved settings, nested as ``Trainer.state_dict()`` holds them."""
        out: dict = {}
        for field in saved_fields():
            *parents, leaf = field.metadata["saved"]
            node = out
            for key in parents:
                node = node.setdefault(key, {})
            node[leaf] = getattr(self, field.name)
        return out


@dataclasses.dataclass(frozen=True)
class Execution(_Declared):
    """How a run is executed: never changes a result, never saved, given again on resume.

    ``backend`` is ``"process"`` (the default: ``workers`` processes, one per CPU this process may
    use unless given, see ``evoes.run.resources``; a generation smaller than
    ``evoes.backends.IN_PROCESS_STEPS`` policy-steps runs serially unless workers are asked for),
    ``"serial"`` (this process; also ``workers=0``), ``"ray"`` (``workers`` Ray actors, on the
    cluster at ``ray_address`` or ``RAY_ADDRESS``, reached within ``ray_connect_timeout``
    seconds, else a local Ray on loopback, with its dashboard if ``ray_dashboard``) or a
    ``Backend`` instance. A worker silent for ``worker_timeout`` seconds is treated as lost; lost
    workers are replaced and their blocks run again. ``engine`` steps each block of episodes:
    ``"gymnasium"`` (any env, its own ``step``), ``"mujoco"`` (gymnasium's MuJoCo locomotion envs
    on ``mujoco.batch.Batch``, ``engine_threads`` threads each) or ``"auto"`` (mujoco for the env
    ids it supports, else gymnasium); both give the same episodes.
    """

    workers: int | None = setting(
        None,
        _optional(validation.non_negative_int),
        doc="worker processes or Ray actors (0: this process; default: one per CPU)",
    )
    backend: str | Backend | None = setting(None, check_backend, doc='"process", "serial", "ray" or a Backend instance')
    ray_address: str | None = setting(
        None, check_address, doc="the Ray cluster to join (default: RAY_ADDRESS, else a local Ray)"
    )
    ray_connect_timeout: float = setting(
        DEFAULT_CONNECT_TIMEOUT, validation.finite_positive, doc="seconds to reach the Ray cluster"
    )
    ray_dashboard: bool = setting(False, validation.boolean, doc="start a local Ray with its dashboard")
    worker_timeout: float = setting(
        DEFAULT_WORKER_TIMEOUT,
        validation.finite_positive,
        doc="seconds a worker holding work may stay silent before it is replaced",
    )
    engine: str = setting(
        "auto", check_engine, doc='"auto", "gymnasium" or "mujoco": how a block of episodes is stepped'
    )
    engine_threads: int = setting(1, validation.positive_int, doc="threads of each worker's MuJoCo batch")


def saved_fields() -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(RunConfig) if f.metadata["saved"] is not None]


def saved_value(state: dict, field: dataclasses.Field):
    """The value of a saved setting in a ``Trainer.state_dict()``-shaped ``state``."""
    value = state
    for key in field.metadata["saved"]:
        value = value[key]
    return value


def restored(state: dict) -> dict:
    """The settings of the run ``state`` saved, as ``Trainer`` keyword arguments."""
    return {field.name: saved_value(state, field) for field in saved_fields()}


def check_saved(state: dict, check) -> None:
    """Every saved setting of a decoded checkpoint through its declared check (``check(fn, name,
    value)`` names the field); resolved ones must be set."""
    for field in saved_fields():
        name, value = ".".join(field.metadata["saved"]), saved_value(state, field)
        if field.metadata["resolved"] and value is None:
            raise ValueError(f"the field {name!r} must be set, got None")
        if field.metadata["check"] is not None and not (
            field.metadata["resolved"] and field.name in ("policy", "behavior")
        ):
            check(field.metadata["check"], name, value)


def split(settings: dict, owner: str = "Trainer") -> tuple[RunConfig, Execution]:
    """``settings`` (keyword arguments) as a checked ``RunConfig`` and ``Execution``; an unknown
    name is a ``TypeError`` with the closest known one."""
    known = parameters()
    for name in settings:
        if name not in known:
            hint = validation.suggestion(name, known)
            raise TypeError(f"{owner}() got an unexpected keyword argument {name!r}{hint}")
    run = {f.name for f in dataclasses.fields(RunConfig)}
    return (
        RunConfig(**{k: v for k, v in settings.items() if k in run}),
        Execution(**{k: v for k, v in settings.items() if k not in run}),
    )


def parameters() -> dict[str, inspect.Parameter]:
    """Every setting as a keyword-only parameter (name, default, annotation), run settings first."""
    return {
        f.name: inspect.Parameter(f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default, annotation=f.type)
        for cls in (RunConfig, Execution)
        for f in dataclasses.fields(cls)
    }


def execution_names() -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(Execution))


def settings_doc() -> str:
    """Every setting with its default and meaning, as ``help(Trainer)`` lists them."""
    lines = []
    for title, cls in (
        ("what the run computes, saved in its checkpoint", RunConfig),
        ("how it runs, never changing a result", Execution),
    ):
        lines.append(f"    Settings: {title} (``{cls.__name__}``):")
        for field in dataclasses.fields(cls):
            lines.append(f"        {field.name} (default {field.default!r}): {field.metadata['doc']}")
    return "\n".join(lines) + "\n"
