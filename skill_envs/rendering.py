"""MuJoCo's OpenGL backend, chosen at the first render rather than at import.

:func:`select_gl_backend` returns the backend offscreen rendering uses in this process:

* ``MUJOCO_GL`` if you set it (``egl``, ``osmesa``, ``glfw``, ...), used as given;
* otherwise the first of ``egl`` (Mesa's or a GPU driver's EGL: no display, no extra package on most
  machines), ``osmesa`` (software, Debian's ``libosmesa6``) and ``glfw`` (only with a display) that
  really works: each is tried in a short subprocess that creates a GL context and renders a frame, so a
  failed attempt cannot leave this process's PyOpenGL bound to the wrong platform.

The choice is cached in this process and written to ``os.environ`` (``MUJOCO_GL``, ``PYOPENGL_PLATFORM``
for EGL and OSMesa), so worker processes started later inherit it and do not probe again. MuJoCo's Python
package fixes its GL context class when ``mujoco`` is first imported (``mujoco.gl_context``); when it was
imported before the choice, the class is switched to the chosen backend's. If no backend works,
:class:`NoRenderingBackendError` names each one tried, why it failed and what to install.

:func:`make_renderer` is what the environments call for their ``mujoco.Renderer``.
"""

from __future__ import annotations

import atexit
import importlib
import os
import subprocess
import sys
import threading
import weakref
from collections.abc import Callable

BACKENDS = ("egl", "osmesa", "glfw")
"""Backends tried, in order, when ``MUJOCO_GL`` is not set."""

INSTALL_HINT = ("install one: `apt-get install libegl1 libgl1` (EGL, tried first) or `apt-get install libosmesa6` "
                "(OSMesa, software rendering); or set MUJOCO_GL to a backend that works here (egl, osmesa, "
                "glfw), or unset it to try each")

_AUTO = "SKILL_ENVS_MUJOCO_GL"
"""Marker in ``os.environ``: ``auto`` while no backend is chosen and MUJOCO_GL is not the user's, then the
backend chosen (a child process that finds ``MUJOCO_GL`` equal to it uses it without probing)."""
_ROBOSUITE_GL = "egl"
"""robosuite writes ``MUJOCO_GL=egl`` when it is imported (unless it is osmesa or glx): not a user's choice."""
_MODULES = {"egl": "mujoco.egl", "osmesa": "mujoco.osmesa", "glfw": "mujoco.glfw"}
_PROBE_TIMEOUT_S = 60.0
_PROBE = """
import mujoco
model = mujoco.MjModel.from_xml_string(
    "<mujoco><worldbody><geom type='box' size='.1 .1 .1' rgba='1 0 0 1'/></worldbody></mujoco>")
data = mujoco.MjData(model)
mujoco.mj_forward(model, data)
renderer = mujoco.Renderer(model, 32, 32)
renderer.update_scene(data)
frame = renderer.render()
renderer.close()
if not frame.any():
    raise SystemExit("RuntimeError: the GL context rendered a blank frame")
print("ok")
"""


class NoRenderingBackendError(RuntimeError):
    """No OpenGL backend for MuJoCo's offscreen rendering works here; ``tried`` maps each to why."""

    def __init__(self, tried: dict[str, str], headline: str = "no OpenGL backend for MuJoCo rendering works here"):
        self.tried = dict(tried)
        lines = [f"{headline}; tried:"] + [f"  {name}: {why}" for name, why in self.tried.items()]
        super().__init__("\n".join([*lines, INSTALL_HINT]))


ProbeFn = Callable[[str], "str | None"]
"""A probe: backend name -> None when it works, else why not."""

_lock = threading.Lock()
_chosen: str | None = None
_at_import: str | None = None
"""MUJOCO_GL when skill_envs was imported (robosuite, imported later, replaces ``glfw`` with ``egl``)."""
_renderers: weakref.WeakSet = weakref.WeakSet()
_atexit_registered = False


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _failure_line(stderr: str) -> str:
    """The exception line of the first traceback in ``stderr`` (or its last non-empty line)."""
    lines = [line.rstrip() for line in stderr.splitlines() if line.strip()]
    seen_traceback = False
    for line in lines:
        if line.startswith("Traceback"):
            seen_traceback = True
        elif seen_traceback and not line.startswith((" ", "\t")) and not line.startswith("Exception ignored"):
            return line
    return lines[-1] if lines else "failed without a message"


def probe_backend(name: str, timeout: float = _PROBE_TIMEOUT_S) -> str | None:
    """Creates a GL context with backend ``name`` and renders a frame, in a subprocess: None if that worked,
    else why not (the error's last line)."""
    if name == "glfw" and not _has_display():
        return "skipped: no display (DISPLAY and WAYLAND_DISPLAY are unset)"
    env = {**os.environ, "MUJOCO_GL": name}
    env.pop(_AUTO, None)
    if name in ("egl", "osmesa"):
        env.setdefault("PYOPENGL_PLATFORM", name)  # as mujoco.egl / mujoco.osmesa set it
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True,
                              timeout=timeout, stdin=subprocess.DEVNULL, check=False)
    except subprocess.TimeoutExpired:
        return f"creating a GL context took over {timeout:.0f} s"
    except OSError as error:
        return f"could not start {sys.executable}: {error}"
    if proc.returncode == 0 and proc.stdout.strip().endswith("ok"):
        return None
    return _failure_line(proc.stderr) + ("" if proc.returncode == 0 else f" (exit status {proc.returncode})")


def user_backend() -> str | None:
    """``MUJOCO_GL`` when it is the user's choice (or a choice already made and inherited), else None.

    Not the user's: unset, or ``egl`` written by robosuite's import in a process where skill_envs found
    MUJOCO_GL unset (the marker says ``auto``). Where robosuite replaced the user's value (``glfw``) with
    ``egl``, the value skill_envs found at its import is the user's."""
    value = os.environ.get("MUJOCO_GL", "").strip().lower()
    if value == _ROBOSUITE_GL and _at_import not in (None, value):
        return _at_import
    if not value:
        return None
    marker = os.environ.get(_AUTO)
    if marker == "auto" and value == _ROBOSUITE_GL:
        return None
    return value


def _loaded_opengl_platform() -> str | None:
    """The platform PyOpenGL bound to if it is already imported here (``egl``, ``osmesa``, ``glx``, ...)."""
    platform = sys.modules.get("OpenGL.platform")
    bound = getattr(platform, "PLATFORM", None) if platform is not None else None
    return type(bound).__module__.rsplit(".", 1)[-1] if bound is not None else None


def _activate(name: str) -> None:
    """Points this process's mujoco at backend ``name`` (env vars, and mujoco.gl_context's class)."""
    os.environ["MUJOCO_GL"] = name
    if name in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", name)
    module_name = _MODULES.get(name)
    if module_name is None:  # another value of the user's (glx, disable, ...): mujoco handles it
        return
    import mujoco
    from mujoco import gl_context

    try:
        context_class = importlib.import_module(module_name).GLContext
    except Exception as error:  # any import failure means this backend cannot run here
        raise NoRenderingBackendError({name: f"{type(error).__name__}: {error}"},
                                      f"MUJOCO_GL={name} cannot be used in this process") from error
    if getattr(gl_context, "GLContext", None) is not context_class:
        gl_context.GLContext = context_class  # mujoco.Renderer reads gl_context.GLContext at construction
        mujoco.GLContext = context_class


def select_gl_backend(probe: ProbeFn | None = None) -> str:
    """The OpenGL backend of this process (see the module docstring); chosen and cached on the first call.

    ``probe`` (a backend name -> None when it works, else why not) replaces :func:`probe_backend`: tests.
    Raises :class:`NoRenderingBackendError` when none works.
    """
    global _chosen
    with _lock:
        if _chosen is not None:
            return _chosen
        user = user_backend()
        if user is not None:
            _activate(user)
            if os.environ.get(_AUTO) != user:  # the user's own choice, not one inherited from a parent's probe
                os.environ.pop(_AUTO, None)
            _chosen = user
            return user
        probe = probe or probe_backend
        loaded = _loaded_opengl_platform()
        tried: dict[str, str] = {}
        for name in BACKENDS:
            if name in ("egl", "osmesa") and loaded not in (None, name):
                tried[name] = f"skipped: PyOpenGL is already bound to the {loaded!r} platform in this process"
                continue
            why = probe(name)
            if why is None:
                _activate(name)
                os.environ[_AUTO] = name
                _chosen = name
                return name
            tried[name] = why
        raise NoRenderingBackendError(tried)


def _close_renderers() -> None:
    """Closes live renderers before interpreter shutdown (mujoco.egl's ``__del__`` fails once its module
    globals are gone, printing "Exception ignored" tracebacks)."""
    for renderer in list(_renderers):
        try:
            renderer.close()
        except Exception:  # noqa: BLE001, S110 - best effort at exit
            pass


def make_renderer(model, height: int, width: int):
    """A ``mujoco.Renderer`` on the backend :func:`select_gl_backend` picks.

    Raises :class:`NoRenderingBackendError` when no backend works or the chosen one cannot create a context
    (``ValueError`` for a size over the model's offscreen buffer passes through)."""
    global _atexit_registered
    backend = select_gl_backend()
    import mujoco

    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except ValueError:
        raise
    except Exception as error:  # NullFunctionError, mujoco.FatalError, RuntimeError, ...
        source = "set by you" if os.environ.get(_AUTO) != backend else "chosen automatically"
        raise NoRenderingBackendError({backend: f"{type(error).__name__}: {error}"},
                                      f"MUJOCO_GL={backend} ({source}) could not create a GL context") from error
    _renderers.add(renderer)
    if not _atexit_registered:  # after the first context, so it runs before mujoco.egl's eglTerminate
        atexit.register(_close_renderers)
        _atexit_registered = True
    return renderer


def picture_skipped(what: str, error: NoRenderingBackendError) -> None:
    """The line a benchmark prints when it cannot draw ``what`` (its numbers are written anyway)."""
    print(f"{what}: not drawn, no rendering backend ({error})", file=sys.stderr, flush=True)


def _reset_for_tests() -> None:
    """Forgets the cached choice (tests only)."""
    global _chosen
    with _lock:
        _chosen = None


def mark_at_import() -> None:
    """Called by ``import skill_envs`` (before robosuite can write MUJOCO_GL): when MUJOCO_GL is unset,
    remember that a later value is not the user's; a marker inherited with another MUJOCO_GL is dropped."""
    global _at_import
    value = os.environ.get("MUJOCO_GL", "").strip().lower()
    _at_import = value or None
    if not value:
        os.environ[_AUTO] = "auto"
    elif os.environ.get(_AUTO) not in (None, "auto", value):
        os.environ.pop(_AUTO, None)


__all__ = ["BACKENDS", "NoRenderingBackendError", "make_renderer", "mark_at_import", "picture_skipped",
           "probe_backend", "select_gl_backend", "user_backend"]
