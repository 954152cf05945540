"""MuJoCo's warnings as Python warnings: nothing written to the working folder, the known noise kept quiet.

MuJoCo prints its warnings to stderr and appends them to ``MUJOCO_LOG.TXT`` in the current folder. Gymnasium's
HalfCheetah model uses the ``settotalmass`` compiler attribute, which MuJoCo 3.3+ reports as deprecated every time
an environment is made: a message about gymnasium's own file that the user cannot act on. :func:`install` routes
MuJoCo's warnings through :func:`warnings.warn` (category :class:`MujocoWarning`, shown once per message by
Python's default filter) and drops that one deprecation; every other MuJoCo warning (an unstable simulation, a
bad model of the user's) is still shown. It leaves a handler the user installed alone.
"""

from __future__ import annotations

import warnings

KNOWN_NOISE = ("compiler attribute 'settotalmass' is deprecated",)


class MujocoWarning(RuntimeWarning):
    """A warning from the MuJoCo library."""


def forward(message: str) -> None:
    if not message.startswith(KNOWN_NOISE):
        warnings.warn(f"MuJoCo: {message}", MujocoWarning, stacklevel=2)


def install() -> bool:
    """Route MuJoCo's warnings through Python's (True), unless a handler is already set (False)."""
    try:
        import mujoco
    except (ImportError, RuntimeError):  # not installed, or an invalid MUJOCO_GL: reported where rendering starts
        return False
    if mujoco.get_mju_user_warning() is not None:
        return False
    mujoco.set_mju_user_warning(forward)
    return True
