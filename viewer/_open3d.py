"""Import Open3D, or say exactly what the machine lacks (one line, exit 2); quiet its log."""
from __future__ import annotations

import contextlib
import ctypes.util
import glob
import os
import re
import sys
import tempfile

from motionlap.toolkit.errors import MissingDependency, MotionlapError

VULKAN_ICD_DIRS = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")


def check_vulkan() -> None:
    """Open3D renders through Vulkan; without a GPU Mesa's lavapipe does it."""
    if ctypes.util.find_library("vulkan") is None:
        raise MotionlapError("no Vulkan loader (libvulkan.so.1): apt-get install libvulkan1 "
                             "mesa-vulkan-drivers")
    icds = [f for d in VULKAN_ICD_DIRS for f in glob.glob(os.path.join(d, "*.json"))]
    if os.environ.get("VK_ICD_FILENAMES") or os.environ.get("VK_DRIVER_FILES"):
        return
    if not icds:
        raise MotionlapError("no Vulkan driver found (no ICD file in /usr/share/vulkan/icd.d): "
                             "apt-get install mesa-vulkan-drivers (software rendering, lavapipe)")


def check_display() -> None:
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise MotionlapError("no display (DISPLAY is not set): run it on a desktop, or on a "
                             "virtual screen: apt-get install xvfb, then xvfb-run -a motionlap "
                             "view ...; `motionlap render` needs no display")
    from .xdisplay import display_answers

    display = os.environ.get("DISPLAY", "")
    if display and not os.environ.get("WAYLAND_DISPLAY") and not display_answers(display):
        # a window on a display nobody serves never appears, and its loop spins forever
        raise MotionlapError(f"the display {display} does not answer (no X server there): "
                             "start one (Xvfb) or set DISPLAY to a running one")


# Open3D's EngineInstance::SelectBackend(RenderingType), exported by libOpen3D but
# not bound in Python; RenderingType is {kDefault, kOpenGL, kVulkan, kMetal}
_SELECT_BACKEND = ("_ZN6open3d13visualization9rendering14EngineInstance13SelectBackend"
                   "ENS1_13RenderingTypeE")
_OPENGL = 1
BACKEND_ENV = "MOTIONLAP_VIEWER_BACKEND"


def window_backend() -> str:
    """The renderer the window asks Filament for: ``opengl`` unless the environment says ``vulkan``.

    Open3D 0.20 defaults to Vulkan. Under Mesa's software rasterisers the
    OpenGL path presents about a third more frames per second (16.5 against
    12.6 at 1280x800, 41.5 against 30.1 at 640x400, alternating runs of the
    viewer bench); Open3D's development branch makes the same choice on
    software Vulkan devices.
    """
    choice = os.environ.get(BACKEND_ENV, "opengl").strip().lower()
    if choice not in ("opengl", "vulkan"):
        raise MotionlapError(f"{BACKEND_ENV}={choice!r}: expected 'opengl' or 'vulkan'")
    return choice


def check_opengl() -> None:
    """A window needs libGL and a GLX driver that can make a context on the display."""
    if ctypes.util.find_library("GL") is None:
        raise MotionlapError("no OpenGL library (libGL.so.1): apt-get install libgl1 "
                             f"libgl1-mesa-dri, or set {BACKEND_ENV}=vulkan")
    if os.environ.get("DISPLAY") and not glx_context_works():
        raise MotionlapError(f"OpenGL cannot make a context on display {os.environ['DISPLAY']} "
                             "(no GLX driver): apt-get install libgl1-mesa-dri (software "
                             f"rendering, llvmpipe), or set {BACKEND_ENV}=vulkan")


def _glx_libraries():
    """libX11 and libGL with the prototypes the GLX probes below call, or None."""
    x11_name, gl_name = ctypes.util.find_library("X11"), ctypes.util.find_library("GL")
    if x11_name is None or gl_name is None:
        return None
    x11, gl = ctypes.CDLL(x11_name), ctypes.CDLL(gl_name)
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XDefaultScreen.argtypes = x11.XCloseDisplay.argtypes = x11.XFree.argtypes = \
        [ctypes.c_void_p]
    gl.glXChooseFBConfig.restype = ctypes.POINTER(ctypes.c_void_p)
    gl.glXChooseFBConfig.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_int),
                                     ctypes.POINTER(ctypes.c_int)]
    gl.glXCreateNewContext.restype = ctypes.c_void_p
    gl.glXCreateNewContext.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int,
                                       ctypes.c_void_p, ctypes.c_int]
    gl.glXDestroyContext.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    gl.glXCreatePbuffer.restype = ctypes.c_ulong
    gl.glXCreatePbuffer.argtypes = [ctypes.c_void_p, ctypes.c_void_p,
                                    ctypes.POINTER(ctypes.c_int)]
    gl.glXDestroyPbuffer.argtypes = [ctypes.c_void_p, ctypes.c_ulong]
    gl.glXMakeContextCurrent.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_ulong,
                                         ctypes.c_void_p]
    gl.glGetString.restype = ctypes.c_char_p
    gl.glGetString.argtypes = [ctypes.c_uint]
    x11.XSync.argtypes = [ctypes.c_void_p, ctypes.c_int]
    return x11, gl


_HANDLER = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p)


@contextlib.contextmanager
def _glx_session():
    """``(x11, gl, display, errors)`` on $DISPLAY with X protocol errors collected, or None.

    Xlib's default handler exits the process on a protocol error (a missing
    driver makes GLX fall back to the server, which refuses the context);
    here an error appends to ``errors`` instead.
    """
    libraries = _glx_libraries()
    if libraries is None:
        yield None
        return
    x11, gl = libraries
    errors = []
    on_error = _HANDLER(lambda display, event: errors.append(1) or 0)
    x11.XSetErrorHandler.restype = ctypes.c_void_p
    x11.XSetErrorHandler.argtypes = [_HANDLER]
    dpy = x11.XOpenDisplay(None)
    if not dpy:
        yield None
        return
    previous = x11.XSetErrorHandler(on_error)
    try:
        yield x11, gl, dpy, errors
    finally:
        x11.XSetErrorHandler(ctypes.cast(previous, _HANDLER) if previous else _HANDLER())
        x11.XCloseDisplay(dpy)


_GLX_RGBA_TYPE, _GLX_DRAWABLE_TYPE, _GLX_PBUFFER_BIT = 0x8014, 0x8010, 0x4
_GLX_PBUFFER_WIDTH, _GLX_PBUFFER_HEIGHT, _GL_RENDERER = 0x8041, 0x8040, 0x1F01


def glx_context_works() -> bool:
    """Whether GLX makes a context on $DISPLAY (the driver loads at context creation).

    Filament aborts the process when it cannot; asking first turns that into
    a message.
    """
    with _glx_session() as glx:
        if glx is None:
            return False
        x11, gl, dpy, errors = glx
        count = ctypes.c_int(0)
        no_attributes = (ctypes.c_int * 1)(0)
        configs = gl.glXChooseFBConfig(dpy, x11.XDefaultScreen(dpy), no_attributes,
                                       ctypes.byref(count))
        if not configs or count.value == 0:
            return False
        ctx = gl.glXCreateNewContext(dpy, configs[0], _GLX_RGBA_TYPE, None, 1)
        x11.XSync(dpy, 0)
        x11.XFree(configs)
        if ctx:
            gl.glXDestroyContext(dpy, ctx)
            x11.XSync(dpy, 0)
        return bool(ctx) and not errors


def gl_renderer() -> str | None:
    """OpenGL's ``GL_RENDERER`` on $DISPLAY (``"llvmpipe (LLVM 15.0.6, 256 bits)"``), or None.

    The string of the driver a window's context gets, read from a context
    made current on a 1x1 pixel buffer (no window is mapped).
    """
    with _glx_session() as glx:
        if glx is None:
            return None
        x11, gl, dpy, errors = glx
        count = ctypes.c_int(0)
        wanted = (ctypes.c_int * 3)(_GLX_DRAWABLE_TYPE, _GLX_PBUFFER_BIT, 0)
        configs = gl.glXChooseFBConfig(dpy, x11.XDefaultScreen(dpy), wanted, ctypes.byref(count))
        if not configs or count.value == 0:
            return None
        try:
            return _renderer_string(x11, gl, dpy, configs[0], errors)
        finally:
            x11.XFree(configs)


def _renderer_string(x11, gl, dpy, config, errors) -> str | None:
    """GL_RENDERER of a context on ``config``, made current on a 1x1 pbuffer."""
    ctx = gl.glXCreateNewContext(dpy, config, _GLX_RGBA_TYPE, None, 1)
    x11.XSync(dpy, 0)   # a refused context's error arrives now, while errors are collected
    if not ctx:
        return None
    size = (ctypes.c_int * 5)(_GLX_PBUFFER_WIDTH, 1, _GLX_PBUFFER_HEIGHT, 1, 0)
    pbuffer = gl.glXCreatePbuffer(dpy, config, size)
    name = None
    try:
        if pbuffer and gl.glXMakeContextCurrent(dpy, pbuffer, pbuffer, ctx):
            text = gl.glGetString(_GL_RENDERER)
            name = text.decode("utf-8", "replace") if text else None
            gl.glXMakeContextCurrent(dpy, 0, 0, None)
    finally:
        if pbuffer:
            gl.glXDestroyPbuffer(dpy, pbuffer)
        gl.glXDestroyContext(dpy, ctx)
        x11.XSync(dpy, 0)
    return None if errors else name


class _VkInstanceCreateInfo(ctypes.Structure):
    _fields_ = [("sType", ctypes.c_int), ("pNext", ctypes.c_void_p), ("flags", ctypes.c_uint),
                ("pApplicationInfo", ctypes.c_void_p), ("enabledLayerCount", ctypes.c_uint),
                ("ppEnabledLayerNames", ctypes.c_void_p), ("enabledExtensionCount", ctypes.c_uint),
                ("ppEnabledExtensionNames", ctypes.c_void_p)]


#: VkPhysicalDeviceType: a device that rasterises on the CPU (lavapipe, SwiftShader).
VK_PHYSICAL_DEVICE_TYPE_CPU = 4


def vulkan_devices() -> list[tuple[str, int]]:
    """``(deviceName, deviceType)`` of every Vulkan physical device ([] without a loader).

    Layers from the environment (the bench's frame-counting overlay) are not
    loaded for this instance: it presents nothing and must not touch their files.
    """
    name = ctypes.util.find_library("vulkan")
    if name is None:
        return []
    vk = ctypes.CDLL(name)
    vk.vkCreateInstance.argtypes = [ctypes.POINTER(_VkInstanceCreateInfo), ctypes.c_void_p,
                                    ctypes.POINTER(ctypes.c_void_p)]
    vk.vkEnumeratePhysicalDevices.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint),
                                              ctypes.c_void_p]
    vk.vkGetPhysicalDeviceProperties.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    vk.vkDestroyInstance.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    instance = ctypes.c_void_p()
    with _without_env("VK_INSTANCE_LAYERS"):
        if vk.vkCreateInstance(ctypes.byref(_VkInstanceCreateInfo(1)), None,
                               ctypes.byref(instance)) != 0:
            return []
    try:
        count = ctypes.c_uint(0)
        vk.vkEnumeratePhysicalDevices(instance, ctypes.byref(count), None)
        devices = (ctypes.c_void_p * count.value)()
        vk.vkEnumeratePhysicalDevices(instance, ctypes.byref(count), devices)
        out = []
        for device in devices[:count.value]:
            # VkPhysicalDeviceProperties: 4 uint32 (api, driver, vendor, device), the
            # type (uint32 at byte 16), then the name (char[256] at byte 20); 4 KiB covers
            # the whole struct with its limits
            props = ctypes.create_string_buffer(4096)
            vk.vkGetPhysicalDeviceProperties(device, props)
            kind = int.from_bytes(props.raw[16:20], sys.byteorder)
            out.append((props.raw[20:276].split(b"\0")[0].decode("utf-8", "replace"), kind))
        return out
    finally:
        vk.vkDestroyInstance(instance, None)


@contextlib.contextmanager
def _without_env(name: str):
    saved = os.environ.pop(name, None)
    try:
        yield
    finally:
        if saved is not None:
            os.environ[name] = saved


#: Renderer names of rasterisers that run on the CPU (Mesa's, Google's, Microsoft's).
SOFTWARE_RENDERERS = re.compile(r"llvmpipe|softpipe|lavapipe|swrast|swiftshader|"
                                r"software rasteri[sz]er|basic render driver", re.IGNORECASE)


def detect_renderer(backend: str) -> tuple[str | None, bool]:
    """The window's renderer: ``(name, software)``; the name None when it cannot be read.

    ``backend`` is :func:`start_window_backend`'s answer: OpenGL is asked for
    its ``GL_RENDERER`` (:func:`gl_renderer`), Vulkan for its first device
    (Filament takes the first). Software: a name Mesa, Google or Microsoft
    give their CPU rasterisers, or a Vulkan device of type CPU. An unknown
    renderer counts as a GPU (the window opens at the full size).
    """
    if backend == "vulkan":
        devices = vulkan_devices()
        if not devices:
            return None, False
        name, kind = devices[0]
        return name, kind == VK_PHYSICAL_DEVICE_TYPE_CPU or bool(SOFTWARE_RENDERERS.search(name))
    name = gl_renderer()
    return name, bool(name and SOFTWARE_RENDERERS.search(name))


def select_opengl(open3d) -> bool:
    """Ask Open3D's Filament engine for its OpenGL backend (before the app starts).

    Returns False, leaving Open3D's default, where the library does not export
    the selector (other Open3D builds).
    """
    libs = glob.glob(os.path.join(os.path.dirname(open3d.__file__), "libOpen3D.so*"))
    if not libs:
        return False
    try:
        select = getattr(ctypes.CDLL(libs[0]), _SELECT_BACKEND)
    except (OSError, AttributeError):
        return False
    select.argtypes, select.restype = [ctypes.c_int], None
    select(_OPENGL)
    return True


def import_open3d(window: bool = False):
    """``open3d``, after checking the display (windows) or the Vulkan driver (offscreen).

    A window's renderer is checked and chosen by :func:`start_window_backend`.
    """
    if window:
        check_display()
    else:
        check_vulkan()
    try:
        import open3d
    except ImportError as e:
        if "libusb" in str(e):
            raise MotionlapError("Open3D needs libusb: apt-get install libusb-1.0-0") from None
        raise MissingDependency("open3d", "viewer", "the viewer") from None
    except OSError as e:  # a shared library the wheel links to is missing
        lib = "libusb-1.0-0" if "libusb" in str(e) else "the library it names"
        raise MotionlapError(f"Open3D cannot load ({e}): apt-get install {lib}") from None
    return open3d


def start_window_backend(open3d) -> str:
    """Choose the window's renderer before the application starts: ``opengl`` or ``vulkan``.

    OpenGL when it can make a context (see :func:`window_backend`), else Open3D's
    default, Vulkan, unless OpenGL was asked for by name. Raises a one-line
    :class:`MotionlapError` naming the package when neither can render.
    """
    choice = window_backend()
    if choice == "opengl":
        try:
            check_opengl()
        except MotionlapError as no_gl:
            if BACKEND_ENV in os.environ:
                raise
            try:
                check_vulkan()
            except MotionlapError:
                raise no_gl from None
            return "vulkan"
        if select_opengl(open3d):
            return "opengl"
    check_vulkan()
    return "vulkan"


# Open3D and Filament print their start-up log (engine, backend, device, feature
# levels: about a dozen lines) from C++ straight to the process's standard output,
# past Python's sys.stdout; their errors go to stderr (measured with Open3D 0.20:
# offscreen with and without a display, the window on OpenGL and on Vulkan, stderr
# stayed empty whenever nothing failed). Only stdout is silenced: a native abort
# (Filament's PreconditionPanic, "Unable to open X11 display") ends the process
# with nothing left to replay, and its explanation is on stderr, which stays.
NATIVE_LOG_FDS = (1,)


def _flush_standard_streams() -> None:
    """Python's and the C library's buffered output, written out before a descriptor moves."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, ValueError, OSError):
            pass
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


class NativeLog:
    """Open3D's and Filament's log, hidden unless ``verbose`` (``--verbose`` of view, render, demo).

    Between :meth:`hide` and :meth:`show` Open3D logs errors only and the
    descriptors of :data:`NATIVE_LOG_FDS` write to a temporary file. As a
    context manager it hides for the block and, when the block raises, writes
    what was captured to stderr (it may explain the error). The window hides
    from its start until its first tick (the Vulkan swapchain is made in the
    first frame), so it calls the two methods itself.

    Parameters
    ----------
    open3d : module
    verbose : bool
        Hide nothing.
    """

    def __init__(self, open3d, verbose: bool = False):
        self.open3d = open3d
        self.verbose = verbose
        self._hidden = None   # (capture file, [(fd, saved copy)], Open3D's previous level)

    @property
    def hidden(self) -> bool:
        return self._hidden is not None

    def hide(self) -> None:
        if self.verbose or self.hidden:
            return
        utility = self.open3d.utility
        level = utility.get_verbosity_level()
        utility.set_verbosity_level(utility.VerbosityLevel.Error)
        _flush_standard_streams()
        capture = tempfile.TemporaryFile()
        saved = []
        for fd in NATIVE_LOG_FDS:
            saved.append((fd, os.dup(fd)))
            os.dup2(capture.fileno(), fd)
        self._hidden = (capture, saved, level)

    def show(self, replay: bool = False) -> None:
        """Put the descriptors and Open3D's level back; ``replay``: the captured text to stderr."""
        if not self.hidden:
            return
        capture, saved, level = self._hidden
        self._hidden = None
        _flush_standard_streams()
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        self.open3d.utility.set_verbosity_level(level)
        with capture:
            if replay:
                capture.seek(0)
                text = capture.read()
                if text:
                    sys.stderr.write(text.decode("utf-8", "replace"))
                    sys.stderr.flush()

    def __enter__(self) -> "NativeLog":
        self.hide()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        self.show(replay=exc_type is not None and issubclass(exc_type, Exception))
        return False
