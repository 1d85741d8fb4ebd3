"""The OpenGL backend is chosen at the first render (skill_envs.rendering): MUJOCO_GL if the user set it,
else the first of EGL, OSMesa and GLFW (with a display) that works; none working is one clear error."""

import json
import os
import subprocess
import sys

import pytest

from skill_envs import rendering
from skill_envs.rendering import NoRenderingBackendError, select_gl_backend

MARKER = rendering._AUTO


@pytest.fixture
def fresh(monkeypatch):
    """No backend chosen yet, no MUJOCO_GL, no display; activating a backend only records it (the real
    choice of this test process, and mujoco's GL context class, are left alone and restored)."""
    monkeypatch.setattr(rendering, "_chosen", None)
    monkeypatch.setattr(rendering, "_at_import", None)
    for name in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv(MARKER, "auto")
    monkeypatch.setattr(rendering, "_loaded_opengl_platform", lambda: None)
    activated: list[str] = []
    monkeypatch.setattr(rendering, "_activate", activated.append)
    return activated


def recording_probe(works: set[str]):
    calls: list[str] = []

    def probe(name: str):
        calls.append(name)
        return None if name in works else f"{name} broke"

    return probe, calls


def test_users_mujoco_gl_is_used_without_probing(fresh, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.delenv(MARKER)
    probe, calls = recording_probe(set())
    assert select_gl_backend(probe) == "osmesa"
    assert calls == [] and fresh == ["osmesa"]
    assert select_gl_backend(probe) == "osmesa" and fresh == ["osmesa"]  # cached


def test_a_choice_inherited_from_a_parent_is_not_probed_again(fresh, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    monkeypatch.setenv(MARKER, "egl")  # what the parent's select_gl_backend left for its children
    rendering.mark_at_import()
    probe, calls = recording_probe(set())
    assert select_gl_backend(probe) == "egl" and calls == []


def test_robosuite_replacing_the_users_glfw_is_undone(fresh, monkeypatch):
    monkeypatch.setattr(rendering, "_at_import", "glfw")  # what skill_envs found at its import
    monkeypatch.delenv(MARKER)
    monkeypatch.setenv("MUJOCO_GL", "egl")  # robosuite's import replaces glfw with egl
    probe, calls = recording_probe(set())
    assert select_gl_backend(probe) == "glfw" and calls == [] and fresh == ["glfw"]


def test_robosuites_egl_is_not_taken_for_the_users_choice(fresh, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")  # robosuite's import writes this; skill_envs saw MUJOCO_GL unset
    assert rendering.user_backend() is None
    probe, calls = recording_probe({"osmesa"})
    assert select_gl_backend(probe) == "osmesa"
    assert calls == ["egl", "osmesa"] and fresh == ["osmesa"]
    assert os.environ[MARKER] == "osmesa"


@pytest.mark.parametrize("works, expected_calls", [
    ({"egl", "osmesa"}, ["egl"]),
    ({"osmesa"}, ["egl", "osmesa"]),
    ({"glfw"}, ["egl", "osmesa", "glfw"]),
])
def test_order_is_egl_then_osmesa_then_glfw(fresh, works, expected_calls):
    probe, calls = recording_probe(works)
    assert select_gl_backend(probe) == expected_calls[-1]
    assert calls == expected_calls and fresh == [expected_calls[-1]]


def test_glfw_needs_a_display(fresh, monkeypatch):
    monkeypatch.setattr(rendering.subprocess, "run", lambda *a, **k: pytest.fail("no probe without a display"))
    assert "no display" in rendering.probe_backend("glfw")


def test_an_opengl_already_bound_skips_the_other_platforms(fresh, monkeypatch):
    monkeypatch.setattr(rendering, "_loaded_opengl_platform", lambda: "glx")
    monkeypatch.setenv("DISPLAY", ":0")
    probe, calls = recording_probe({"egl", "osmesa", "glfw"})
    assert select_gl_backend(probe) == "glfw" and calls == ["glfw"]


def test_none_working_is_one_clear_error(fresh):
    def probe(name):
        return rendering.probe_backend(name) if name == "glfw" else f"{name}: could not create a context"

    with pytest.raises(NoRenderingBackendError) as caught:
        select_gl_backend(probe)
    message = str(caught.value)
    assert set(caught.value.tried) == {"egl", "osmesa", "glfw"}
    for expected in ("egl: egl: could not create a context", "osmesa: osmesa: could not create a context",
                     "glfw: skipped: no display", "apt-get install libegl1 libgl1", "libosmesa6", "MUJOCO_GL"):
        assert expected in message, message
    assert rendering._chosen is None  # nothing cached: a later call tries again


def test_failure_line_is_the_exception_not_the_traceback():
    stderr = ("Traceback (most recent call last):\n  File \"<string>\", line 7, in <module>\n"
              "OpenGL.error.NullFunctionError: Attempt to call an undefined function OSMesaCreateContextExt\n"
              "Exception ignored in: <function GLContext.__del__ at 0x7f>\nTraceback (most recent call last):\n"
              "AttributeError: 'GLContext' object has no attribute '_context'\n")
    assert rendering._failure_line(stderr).startswith("OpenGL.error.NullFunctionError: Attempt to call")


def test_a_backend_that_cannot_create_a_context_is_the_clear_error(monkeypatch):
    import mujoco

    def broken(*args, **kwargs):
        raise RuntimeError("Failed to create OSMesa GL context.")

    monkeypatch.setattr(rendering, "select_gl_backend", lambda: "osmesa")
    monkeypatch.setattr(mujoco, "Renderer", broken)
    with pytest.raises(NoRenderingBackendError, match="MUJOCO_GL=osmesa .*could not create a GL context"):
        rendering.make_renderer(None, 16, 16)


def test_show_demos_without_a_backend_still_writes_the_timelines(tmp_path, monkeypatch, capsys):
    from benchmarks.commands.show_demos import ShowConfig, show

    def none(probe=None):
        raise NoRenderingBackendError({"egl": "broke"})

    monkeypatch.setattr(rendering, "select_gl_backend", none)
    paths = show(ShowConfig(robot="Sawyer", out=str(tmp_path), demos=1, frames=2, width=32, height=24))
    assert list(paths) == ["label_timelines"] and os.path.getsize(paths["label_timelines"]) > 0
    assert not (tmp_path / "contact_sheet.png").exists()
    assert "contact_sheet.png (and its replay check): not drawn, no rendering backend" in capsys.readouterr().err


RENDER_WITHOUT_MUJOCO_GL = """
import json, os, gymnasium as gym, skill_envs
from skill_envs.rendering import select_gl_backend
env = gym.make("SkillEnvs/Push-Sawyer-v0", render_mode="rgb_array", width=96, height=64)
env.reset(seed=0)
frame = env.render()
print(json.dumps({"shape": list(frame.shape), "std": float(frame.std()), "backend": select_gl_backend(),
                  "MUJOCO_GL": os.environ.get("MUJOCO_GL")}))
"""


def test_rendering_with_mujoco_gl_unset_picks_a_working_backend(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", MARKER)}
    proc = subprocess.run([sys.executable, "-c", RENDER_WITHOUT_MUJOCO_GL], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["shape"] == [64, 96, 3] and out["std"] > 5.0, out  # a picture, not a blank frame
    assert out["backend"] in rendering.BACKENDS and out["MUJOCO_GL"] == out["backend"]  # children inherit it
    assert "Exception ignored" not in proc.stderr, proc.stderr[-3000:]  # renderers closed before shutdown
