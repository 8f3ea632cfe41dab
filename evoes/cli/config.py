"""YAML run configurations, checked against the code they configure.

A config names the strategy (and its hyperparameters), the env (an id, or an id and kwargs), the
policy (a name, or a name and its constructor arguments), any setting of a run
(``evoes.run.run_config``) and any keyword argument of ``Trainer.fit``. The allowed keys and their
types are read from those declarations, so a new setting is a new key without touching this file;
omitted keys take the Python API's defaults.
"""

import difflib
import functools
import inspect
import os


from evoes import CheckpointError, Trainer, policies
from evoes.run import fit_loop, run_config
from evoes.util.validation import quoted
from evoes.behaviors import BEHAVIORS
from evoes.run.config_file import COMMAND_ARGUMENTS, describe, fit_config, plain
from evoes.run import run_folder
from evoes.run.run_folder import checkpoint_path
from evoes.util.signatures import keyword_parameters
from evoes.strategies import STRATEGIES, get_strategy
from evoes.cli import config_types
from evoes.cli.safe_yaml import YAML_DEPTH, YAML_NODES, ConfigError, load_yaml, read_yaml  # noqa: F401 (part of this module's API)

# Settings that the config spells as sections of their own (env_kwargs is env.kwargs), and the
# fit arguments that belong to the command, not to the run (where it logs and checkpoints).
TRAINER_SECTIONS = ("env_kwargs", "policy")
FIT_OWNED_BY_COMMAND = COMMAND_ARGUMENTS


# -- the allowed keys, from the signatures -----------------------------------------------------
def _keyword_parameters(method, skip=()) -> dict[str, inspect.Parameter]:
    return {p.name: p for p in keyword_parameters(method, skip)[0]}


def trainer_parameters() -> dict[str, inspect.Parameter]:
    """The run's settings that are top-level keys (``evoes.run.run_config``)."""
    return {name: p for name, p in run_config.parameters().items() if name not in TRAINER_SECTIONS}


def fit_parameters() -> dict[str, inspect.Parameter]:
    return _keyword_parameters(Trainer.fit, FIT_OWNED_BY_COMMAND)


def top_level_keys() -> dict[str, tuple]:
    """Key → (annotation, default) of every top-level setting but the three sections."""
    return {name: (p.annotation, p.default) for name, p in {**trainer_parameters(), **fit_parameters()}.items()}


def strategy_parameters(cls: type, hyperparameters: dict) -> dict[str, inspect.Parameter]:
    """The keyword arguments ``cls`` accepts, as it declares them (``Strategy.keywords``): a
    mixture's include those of the base strategy that ``hyperparameters`` names."""
    return {name: row.parameter() for name, row in cls.keywords(hyperparameters).items()}


def policy_parameters(cls) -> dict[str, inspect.Parameter]:
    parameters = _keyword_parameters(cls.__init__)
    return dict(list(parameters.items())[2:])  # after (observation_space, action_space)


def policy_registry():
    return policies.POLICIES


def policy_names() -> list[str]:
    registry = policy_registry()
    return sorted(registry.names())


def policy_class(name: str):
    registry = policy_registry()
    try:
        return registry.get(name) if name in registry else None
    except ValueError:
        return None


def _check_keys(given: dict, allowed: dict, where: str, source: str) -> None:
    for key in given:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), list(allowed), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            section = f" in {where.rstrip('.')}" if where else ""
            raise ConfigError(
                f"{source}: unknown key {quoted(where + str(key))}{hint}; allowed keys{section}: {', '.join(sorted(allowed))}"
            )


def _check_type(key: str, value, annotation, default, source: str):
    try:
        return config_types.coerce(annotation, default, value)
    except TypeError:
        raise ConfigError(
            f"{source}: {key} must be {config_types.describe(annotation, default)}, got {quoted(value)}"
        ) from None


def _unknown_name(kind: str, key: str, name, known: list[str], source: str) -> ConfigError:
    close = difflib.get_close_matches(str(name), known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return ConfigError(f"{source}: {key}: unknown {kind} {quoted(name)}{hint}; known: {', '.join(known)}")


# -- reading and checking -----------------------------------------------------------------------
def read(path: str | os.PathLike, overrides=()) -> dict:
    """The config in ``path`` with ``key=value`` overrides applied (dotted keys reach into
    sections: ``strategy.sigma=0.05``, ``env.kwargs.reset_noise_scale=0``), checked."""
    path = os.fspath(path)
    config = read_yaml(path)
    if config is None:
        config = {}
    if not isinstance(config, dict):
        raise ConfigError(f"{path}: a config is a mapping of keys to values, got {type(config).__name__}")
    for item in overrides:
        apply_override(config, item, path)
    return check(config, path)


def apply_override(config: dict, item: str, source: str = "--set") -> None:
    key, sep, text = item.partition("=")
    if not sep or not key:
        raise ConfigError(f"--set {quoted(item)}: write key=value, for example --set strategy.sigma=0.05")
    value = load_yaml(text, f"--set {quoted(item)}: the value") if text else None
    parts = key.split(".")
    node = config
    for depth, part in enumerate(parts[:-1]):
        child = node.get(part)
        if isinstance(child, str) and depth == 0 and part in ("strategy", "policy", "env"):
            child = {"id" if part == "env" else "name": child}
        elif child is None:
            child = {}
        elif not isinstance(child, dict):
            raise ConfigError(
                f"{source}: --set {key}: {'.'.join(parts[: depth + 1])} is {quoted(child)}, not a section"
            )
        node[part] = child
        node = child
    node[parts[-1]] = value


def check(config: dict, source: str) -> dict:
    """A normalised copy of ``config``: strategy, env and policy as mappings, types checked,
    names known. Raises ``ConfigError`` naming ``source`` and the key."""
    allowed = {"strategy": None, "env": None, "policy": None, **top_level_keys()}
    _check_keys(config, allowed, "", source)
    for required in ("strategy", "env"):
        if config.get(required) is None:
            raise ConfigError(
                f"{source}: {required} is required (for example {'strategy: maxent' if required == 'strategy' else 'env: evoes/HalfCheetah-v5'})"
            )
    out = {}

    strategy = config["strategy"]
    strategy = {"name": strategy} if isinstance(strategy, str) else strategy
    if not isinstance(strategy, dict) or not isinstance(strategy.get("name"), str):
        raise ConfigError(
            f"{source}: strategy must be a name or a mapping with a name, for example 'strategy: {{name: maxent, sigma: 0.02}}', got {quoted(config['strategy'])}"
        )
    if strategy["name"] not in STRATEGIES:
        raise _unknown_name("strategy", "strategy.name", strategy["name"], STRATEGIES.names(), source)
    hyperparameters = {k: v for k, v in strategy.items() if k != "name"}
    parameters = strategy_parameters(STRATEGIES.get(strategy["name"]), hyperparameters)
    _check_keys(hyperparameters, {"name": None, **parameters}, "strategy.", source)
    out["strategy"] = {"name": strategy["name"]}
    for key, value in hyperparameters.items():
        p = parameters[key]
        out["strategy"][key] = _check_type(f"strategy.{key}", value, p.annotation, p.default, source)
    if "base" in hyperparameters and hyperparameters["base"] not in STRATEGIES:
        raise _unknown_name("strategy", "strategy.base", hyperparameters["base"], STRATEGIES.names(), source)
    fitness = hyperparameters.get("fitness")
    if isinstance(fitness, str) and fitness not in BEHAVIORS:
        raise _unknown_name("behaviour", "strategy.fitness", fitness, BEHAVIORS.names(), source)

    env = config["env"]
    env = {"id": env} if isinstance(env, str) else env
    if not isinstance(env, dict) or not isinstance(env.get("id"), str):
        raise ConfigError(
            f"{source}: env must be a Gymnasium id or a mapping with an id, for example "
            f"'env: {{id: evoes/HalfCheetah-v5, kwargs: {{reset_noise_scale: 0.1}}}}', got {quoted(config['env'])}"
        )
    _check_keys(env, {"id": None, "kwargs": None}, "env.", source)
    import gymnasium as gym

    if env["id"] not in gym.registry:
        evoes_ids = sorted(i for i in gym.registry if i.startswith("evoes/"))
        close = difflib.get_close_matches(env["id"], list(gym.registry), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ConfigError(
            f"{source}: env: unknown Gymnasium id {quoted(env['id'])}{hint}; evoes envs: {', '.join(evoes_ids)}; "
            f"any id registered with Gymnasium works"
        )
    kwargs = env.get("kwargs") or {}
    if not isinstance(kwargs, dict):
        raise ConfigError(f"{source}: env.kwargs must be a mapping of keyword arguments, got {quoted(kwargs)}")
    out["env"] = {"id": env["id"], "kwargs": dict(kwargs)}

    if config.get("policy") is not None:
        policy = config["policy"]
        policy = {"name": policy} if isinstance(policy, str) else policy
        if not isinstance(policy, dict) or not isinstance(policy.get("name"), str):
            raise ConfigError(
                f"{source}: policy must be a name or a mapping with a name, for example "
                f"'policy: {{name: mlp, hidden: [64, 64]}}', got {quoted(config['policy'])}"
            )
        cls = policy_class(policy["name"])
        if cls is None:
            raise _unknown_name("policy", "policy.name", policy["name"], policy_names(), source)
        parameters = policy_parameters(cls)
        _check_keys(policy, {"name": None, **parameters}, "policy.", source)
        out["policy"] = {"name": policy["name"]}
        for key, value in policy.items():
            if key != "name":
                p = parameters[key]
                out["policy"][key] = _check_type(f"policy.{key}", value, p.annotation, p.default, source)

    for key, value in config.items():
        if key in ("strategy", "env", "policy"):
            continue
        annotation, default = allowed[key]
        out[key] = _check_type(key, value, annotation, default, source)
    behavior = out.get("behavior")
    if isinstance(behavior, str) and behavior not in BEHAVIORS:
        raise _unknown_name("behaviour", "behavior", behavior, BEHAVIORS.names(), source)
    for key, p in fit_parameters().items():
        if p.default is inspect.Parameter.empty and out.get(key) is None:
            raise ConfigError(f"{source}: {key} is required (for example '{key}: 100')")
    if isinstance(out.get("init_from"), str):
        out["init_from"] = checkpoint_in(out["init_from"], f"{source}: init_from")
    return out


def load_trainer(path: str, **overrides) -> Trainer:
    """``Trainer.load`` of a checkpoint or a run directory's, with its refusals as ``ConfigError``."""
    checkpoint = checkpoint_in(path)
    try:
        return Trainer.load(checkpoint, **overrides)
    except CheckpointError as error:
        raise ConfigError(str(error)) from None  # it names the file already
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{checkpoint}: {error}") from None


def resume_trainer(run_dir: str, config: dict, source: str, **overrides) -> Trainer:
    """The trainer of ``run_dir``'s checkpoint, resumed as ``config`` (``source``, the run's
    config.yaml) asks: its execution settings checked and blamed on ``source``, and every run
    setting it gives compared with what the checkpoint was trained with. A config edit that the
    checkpoint would override is refused, never kept silently."""
    execution = {**execution_arguments(config), **overrides}
    try:
        run_config.Execution(**execution_arguments(config))
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{source}: {error}") from None
    checkpoint = checkpoint_in(run_dir)
    kwargs = config["env"]["kwargs"]
    if kwargs:  # the user's config names them: env files included, they are the user's, not only the checkpoint's
        saved = _saved_env_kwargs(checkpoint)
        if plain(kwargs) != plain(saved):
            raise ConfigError(_overridden(source, checkpoint, [("env.kwargs", kwargs, saved)]))
        execution["env_kwargs"] = kwargs
    trainer = load_trainer(checkpoint, **execution)
    differences = _differences(config, describe(trainer), trainer)
    if differences:
        trainer.close()
        raise ConfigError(_overridden(source, checkpoint, differences))
    return trainer


def _saved_env_kwargs(checkpoint: str) -> dict:
    from evoes import checkpoint as checkpoints

    try:
        return checkpoints.load(checkpoint)["env_kwargs"]
    except CheckpointError as error:
        raise ConfigError(str(error)) from None


def _differences(config: dict, described: dict, trainer: Trainer) -> list[tuple[str, object, object]]:
    """(key, the config's value, the checkpoint's) of each run setting ``config`` gives that the
    trained run (``described``) does not have."""
    out = []
    if config["strategy"]["name"] != described["strategy"]["name"]:
        out.append(("strategy.name", config["strategy"]["name"], described["strategy"]["name"]))
    hyperparameters = plain(trainer.strategy.hyperparameters())
    out += [
        (f"strategy.{k}", v, hyperparameters.get(k))
        for k, v in config["strategy"].items()
        if k != "name" and plain(v) != hyperparameters.get(k)
    ]
    if config["env"]["id"] != trainer.env_id:
        out.append(("env.id", config["env"]["id"], trainer.env_id))
    if plain(config["env"]["kwargs"]) != plain(trainer.env_kwargs) and config["env"]["kwargs"]:
        out.append(("env.kwargs", config["env"]["kwargs"], trainer.env_kwargs))
    if "policy" in config:
        policy = described["policy"] if isinstance(described["policy"], dict) else {"name": described["policy"]}
        arguments = plain(trainer.policy.arguments())
        if config["policy"]["name"] != policy["name"]:
            out.append(("policy.name", config["policy"]["name"], policy["name"]))
        out += [
            (f"policy.{k}", v, arguments.get(k))
            for k, v in config["policy"].items()
            if k != "name" and plain(v) != arguments.get(k)
        ]
    for field in run_config.saved_fields():
        key = field.name
        if (
            key in config
            and key not in ("policy", "env_kwargs")
            and config[key] is not None
            and plain(config[key]) != described.get(key)
        ):
            out.append((key, config[key], described.get(key)))
    return out


def _overridden(source: str, checkpoint: str, differences) -> str:
    listed = "; ".join(
        f"{key} is {quoted(given)}, the checkpoint's {quoted(saved)}" for key, given, saved in differences
    )
    return (
        f"{source}: {listed}. A resumed run keeps the settings its checkpoint ({checkpoint}) was trained with: put "
        f"the value{'s' if len(differences) > 1 else ''} back, or train a new run (evoes train) to change "
        f"{'them' if len(differences) > 1 else 'it'}"
    )


def check_resumed_fit(trainer: Trainer, config: dict, source: str) -> None:
    """The ``fit`` keys of a resumed run's config (its generations as the total the run goes to),
    checked as ``fit`` checks them, blamed on ``source``."""
    try:
        trainer.check_fit(**fit_arguments(config))
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{source}: {error}") from None


def checkpoint_in(path: str, what: str = "checkpoint") -> str:
    """``path`` itself, or the checkpoint of the run directory ``path``."""
    candidate = checkpoint_path(path) if os.path.isdir(path) else path
    if not os.path.isfile(candidate):
        raise ConfigError(f"{what}: no checkpoint at {candidate}")
    return candidate


# -- building the run ------------------------------------------------------------------------------
def trainer_arguments(config: dict, source: str) -> dict:
    """Keyword arguments of ``Trainer`` for ``config`` (strategy and env included)."""
    accepted = trainer_parameters()
    hyperparameters = {k: v for k, v in config["strategy"].items() if k != "name"}
    try:
        strategy = get_strategy(config["strategy"]["name"], **hyperparameters)
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{source}: strategy: {error}") from None
    arguments = {"strategy": strategy, "env": config["env"]["id"]}
    if config["env"]["kwargs"]:
        arguments["env_kwargs"] = config["env"]["kwargs"]
    if "policy" in config:
        policy = config["policy"]
        options = {k: v for k, v in policy.items() if k != "name"}
        arguments["policy"] = functools.partial(policy_class(policy["name"]), **options) if options else policy["name"]
    arguments.update((key, value) for key, value in config.items() if key in accepted)
    return arguments


def execution_arguments(config: dict) -> dict:
    """The settings of how to run (workers, backend, engine) to give again when resuming."""
    return {
        k: config[k] for k in run_config.execution_names() if k in config and (config[k] is not None or k == "workers")
    }


def fit_arguments(config: dict) -> dict:
    return {key: config[key] for key in fit_parameters() if key in config}


def build_trainer(config: dict, source: str) -> Trainer:
    arguments = trainer_arguments(config, source)
    try:
        return Trainer(**arguments)
    except (TypeError, ValueError) as error:
        raise ConfigError(f"{source}: {error}") from None


def resolved(config: dict, trainer: Trainer, fit=None) -> dict:
    """``config`` with every omitted key filled in as the run uses it (``config_file.fit_config``,
    the writer ``Trainer.fit(log_dir=)`` uses too: the strategy's hyperparameters, the env's preset
    choices, the budget's generations), a key the config gives keeping its value; ``fit``: the
    ``fit_loop.prepare``d arguments of the run (by default those of the config's ``fit`` keys)."""
    fit = fit if fit is not None else fit_loop.prepare(trainer, **fit_arguments(config))
    return fit_config(trainer, fit.budget, fit.fit_keys, given=config)


def write(config: dict, path: str | os.PathLike, comment: str = "") -> None:
    run_folder.write_config(path, config, comment)
