"""Whether this process can give a widget an OpenGL 3.2+ context, asked without touching VTK (which aborts
the process where there is none)."""
from __future__ import annotations

from PySide6.QtGui import QGuiApplication, QOffscreenSurface, QOpenGLContext, QSurfaceFormat

_GL_RENDERER = 0x1F01
_NO_GL_PLATFORMS = ("offscreen", "minimal", "vnc")


def opengl_available() -> tuple[bool, str]:
    """Whether a widget can get an OpenGL 3.2+ context here, and a sentence saying why (not).

    Needs a ``QGuiApplication``. Probes with a ``QOffscreenSurface`` and a ``QOpenGLContext``, which
    fail cleanly where VTK would abort; nothing is drawn.
    """
    app = QGuiApplication.instance()
    if app is None:
        return False, "no Qt application is running yet, so OpenGL cannot be probed"
    platform = QGuiApplication.platformName()
    if platform in _NO_GL_PLATFORMS:
        return False, (f"the Qt platform {platform!r} gives windows no OpenGL context; run MoFusion Studio "
                       "on a desktop session or under Xvfb to see the 3D view")
    fmt = QSurfaceFormat()
    fmt.setVersion(3, 2)
    fmt.setProfile(QSurfaceFormat.OpenGLContextProfile.CoreProfile)
    surface = QOffscreenSurface()
    surface.setFormat(fmt)
    surface.create()
    try:
        if not surface.isValid():
            return False, f"the Qt platform {platform!r} could not create an OpenGL surface"
        ctx = QOpenGLContext()
        ctx.setFormat(fmt)
        if not ctx.create():
            return False, (f"no OpenGL context could be created on the Qt platform {platform!r} "
                           "(is a graphics driver or Mesa installed?)")
        if not ctx.makeCurrent(surface):
            return False, "an OpenGL context was created but could not be made current"
        try:
            major, minor = ctx.format().version()
            renderer = ctx.functions().glGetString(_GL_RENDERER) or "unknown renderer"
        finally:
            ctx.doneCurrent()
        if (major, minor) < (3, 2):
            return False, f"OpenGL {major}.{minor} ({renderer}) found; the 3D view needs OpenGL 3.2 or newer"
        return True, f"OpenGL {major}.{minor} ({renderer})"
    finally:
        surface.destroy()
