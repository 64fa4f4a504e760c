"""The viewer's commands without a window: flags reach the session and the renderer, and
Open3D's and Filament's native log stays hidden unless asked for."""
import os
import types

import numpy as np
import pytest

from motionlap.toolkit.cli import main
from motionlap.toolkit.io import load_motion
from motionlap.viewer._open3d import NativeLog


class FakeWindow:
    """Stands in for motionlap.viewer.app.EditorWindow: keeps what ``motionlap view`` gave it."""

    made = []

    def __init__(self, session, **options):
        self.session, self.options = session, options
        FakeWindow.made.append(self)

    def run(self):
        pass


@pytest.fixture
def fake_window(monkeypatch):
    import motionlap.viewer.app

    FakeWindow.made = []
    monkeypatch.setattr(motionlap.viewer.app, "EditorWindow", FakeWindow)
    return FakeWindow.made


def test_view_scale_and_verbose_reach_the_session_and_the_window(bundled_walk, tmp_path,
                                                                 fake_window):
    assert main(["view", str(bundled_walk), "--out", str(tmp_path), "--restore", "no",
                 "--scale", "0.5", "--verbose"]) == 0
    (win,) = fake_window
    P = load_motion(bundled_walk).positions()
    assert np.allclose(win.session.positions, 0.5 * P)
    assert np.allclose(win.session.outcome.positions, 0.5 * P)   # no constraints: unchanged
    assert win.options["verbose"] is True
    assert main(["view", str(bundled_walk), "--out", str(tmp_path), "--restore", "no"]) == 0
    assert np.allclose(fake_window[1].session.positions, P)
    assert fake_window[1].options["verbose"] is False


def test_render_scale_and_verbose_reach_the_renderer(bundled_walk, tmp_path, monkeypatch):
    import motionlap.viewer.render

    calls = []
    monkeypatch.setattr(motionlap.viewer.render, "render_clip",
                        lambda motion, edits, output, **kw: calls.append((motion, kw)))
    out = os.fspath(tmp_path / "r.png")
    assert main(["render", str(bundled_walk), "-o", out, "--scale", "2"]) == 0
    assert main(["render", str(bundled_walk), "-o", out, "--verbose"]) == 0
    P = load_motion(bundled_walk).positions()
    (scaled, quiet), (plain, verbose) = calls
    assert np.allclose(scaled.positions(), 2 * P) and np.allclose(plain.positions(), P)
    assert quiet["verbose"] is False and verbose["verbose"] is True


class FakeOpen3D:
    """The part of ``open3d.utility`` NativeLog uses, recording the verbosity levels set."""

    def __init__(self):
        self.levels = ["Info"]
        levels = types.SimpleNamespace(Error="Error")
        self.utility = types.SimpleNamespace(
            VerbosityLevel=levels, get_verbosity_level=lambda: self.levels[-1],
            set_verbosity_level=self.levels.append)


def native_print(text):
    """What Filament does: write to file descriptor 1, past Python's sys.stdout."""
    os.write(1, text.encode())


def test_native_log_is_hidden_then_stdout_works_again(capfd):
    o3d = FakeOpen3D()
    with NativeLog(o3d):
        native_print("FEngine created\n")
        assert o3d.levels[-1] == "Error"
    native_print("after\n")
    print("python after", flush=True)
    out, err = capfd.readouterr()
    assert out == "after\npython after\n" and err == ""
    assert o3d.levels == ["Info", "Error", "Info"]


def test_native_log_is_replayed_on_stderr_when_the_block_fails(capfd):
    with pytest.raises(RuntimeError, match="no surface"):
        with NativeLog(FakeOpen3D()):
            native_print("Unable to open X11 display\n")
            raise RuntimeError("no surface")
    out, err = capfd.readouterr()
    assert out == "" and "Unable to open X11 display" in err


def test_native_log_verbose_hides_nothing(capfd):
    o3d = FakeOpen3D()
    log = NativeLog(o3d, verbose=True)
    log.hide()
    assert not log.hidden
    native_print("FEngine created\n")
    log.show()
    assert capfd.readouterr().out == "FEngine created\n"
    assert o3d.levels == ["Info"]


@pytest.mark.parametrize("flags, message", [
    (["--width", "0"], "width (--width): the picture must be 16 to 8192 pixels, found 0"),
    (["--height", "-3"], "height (--height): the picture must be 16 to 8192 pixels, found -3"),
    (["--width", "100000"], "width (--width): the picture must be 16 to 8192 pixels"),
    (["--frame", "99999"], "frame (--frame): 99999 is out of range: the clip has frames 0..359"),
    (["--ghosts", "-1"], "ghosts (--ghosts): expected a whole number of frames >= 0"),
])
def test_render_refuses_what_filament_cannot_draw(bundled_walk, tmp_path, capsys, flags,
                                                  message):
    """Before Filament sees them (a zero width aborted the process): one line, exit 2."""
    out = tmp_path / "r.png"
    assert main(["render", str(bundled_walk), "-o", str(out), *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith("motionlap: ") and message in err and err.count("\n") == 1
    assert not out.exists()


def test_view_refuses_a_window_it_cannot_open(bundled_walk, tmp_path, capsys):
    assert main(["view", str(bundled_walk), "--out", str(tmp_path), "--restore", "no",
                 "--width", "0"]) == 2
    assert "width (--width): the window must be 16 to 8192 pixels" in capsys.readouterr().err


def test_view_on_a_display_nobody_serves_is_a_clear_error(bundled_walk, tmp_path, capsys,
                                                          monkeypatch):
    """A window on a dead display never appeared and its loop spun forever."""
    from motionlap.viewer.xdisplay import free_display

    monkeypatch.setenv("DISPLAY", f":{free_display(200)}")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(bundled_walk), "--out", str(tmp_path), "--restore", "no"]) == 2
    err = capsys.readouterr().err
    assert "does not answer (no X server there)" in err and err.count("\n") == 1
