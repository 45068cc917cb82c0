"""The ``MUJOCO_GL`` setting, checked before MuJoCo is imported.

``import mujoco`` reads ``MUJOCO_GL`` and raises a bare ``RuntimeError`` on a value it does
not know, so a typo in it (``MUJOCO_GL=elg``) stopped every command, even those that render
nothing, with a traceback from inside MuJoCo. :func:`check_mujoco_gl` applies MuJoCo's own
rule first (the values its ``rendering/classic/gl_context.py`` accepts, case and spaces
ignored) and says in one line what is wrong. This module does not import MuJoCo.
"""

from __future__ import annotations

import os
import platform
from collections.abc import Mapping

from core.errors import ProbeError

#: values that turn MuJoCo's rendering off
OFF = ("disable", "disabled", "off", "false", "0")
#: values every platform accepts ("" is unset: MuJoCo's default)
COMMON = ("enable", "enabled", "on", "true", "1", "glfw", "")
#: the platform's own back ends
PLATFORM = {"Linux": ("glx", "egl", "osmesa"), "Windows": ("wgl",), "Darwin": ("cgl",)}


def valid_mujoco_gl(system: str | None = None) -> tuple[str, ...]:
    """Every value of ``MUJOCO_GL`` that MuJoCo accepts on ``system`` (default: this one)."""
    return OFF + COMMON + PLATFORM.get(system or platform.system(), ())


def check_mujoco_gl(environ: Mapping[str, str] | None = None, system: str | None = None) -> None:
    """A one-line :class:`ProbeError` when ``MUJOCO_GL`` (in ``environ``, default the
    process's environment) holds a value MuJoCo would refuse on import."""
    env = os.environ if environ is None else environ
    raw = env.get("MUJOCO_GL", "")
    if raw.lower().strip() not in valid_mujoco_gl(system):
        backends = PLATFORM.get(system or platform.system(), ())
        raise ProbeError(
            f"MUJOCO_GL={raw!r} is not a value MuJoCo knows; expected one of "
            f"{', '.join(backends + ('glfw',))} or unset (egl renders offscreen without a display)"
        )
