"""Defaults evoes uses for registered tasks: which behaviour, policy and horizon."""

from dataclasses import dataclass


@dataclass(frozen=True)
class Preset:
    """How evoes runs an env id when the user does not say otherwise."""

    behavior: str = "final_obs"
    policy: str = "mlp"
    horizon: int | None = None
    description: str = ""


PRESETS: dict[str, Preset] = {
    "evoes/InterferencePattern-v0": Preset(
        behavior="final_obs",
        policy="constant",
        horizon=1,
        description="S1: x is the action (constant policy), the BC is f(x) = 5 sin(x/5) sin(20x).",
    ),
}


def preset_for(env_id: str | None) -> Preset | None:
    return PRESETS.get(env_id) if env_id else None
