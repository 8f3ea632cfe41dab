"""MuJoCo's warnings through Python's ``warnings``, without one every user sees on every run.

Gymnasium's ``half_cheetah.xml`` uses the compiler attribute ``settotalmass``, which MuJoCo 3.3+
reports as deprecated each time the model is compiled: on every HalfCheetah env a run makes, in
every worker. That message is dropped (it is gymnasium's model, not the user's); every other
MuJoCo warning becomes a ``RuntimeWarning`` (or goes to a handler the user had installed).
"""

import warnings

import mujoco

DROPPED = ("compiler attribute 'settotalmass' is deprecated",)


def install() -> None:
    """Route MuJoCo's warnings through ``on_warning`` (idempotent)."""
    current = mujoco.get_mju_user_warning()
    if getattr(current, "__evoes__", False):
        return
    previous = current

    def on_warning(message: str) -> None:
        if message.startswith(DROPPED):
            return
        if previous is not None:
            previous(message)
        else:
            warnings.warn(f"MuJoCo: {message}", RuntimeWarning, stacklevel=2)

    on_warning.__evoes__ = True
    mujoco.set_mju_user_warning(on_warning)
