"""Whether ``render_mode="human"`` can open a window here, and the warning when it cannot.

A ``"human"`` env shows its frames in a matplotlib window. That needs matplotlib, an interactive
backend and, on Linux and the other X11/Wayland systems, a display. :func:`display_problem` names
what is missing without importing matplotlib (it reads the backend only when the program already
imported it) and without opening anything; :func:`warn_no_window` gives the ``UserWarning``
(:func:`human_render_warning`) the envs give once, at construction, when it is not None.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import sys
from types import FrameType
from typing import Optional

__all__ = ["NON_INTERACTIVE_BACKENDS", "display_problem", "human_render_warning", "warn_no_window"]

#: matplotlib backends that draw to files or memory only (lower case).
NON_INTERACTIVE_BACKENDS = frozenset(
    {"agg", "cairo", "pdf", "pgf", "ps", "svg", "template", "module://matplotlib_inline.backend_inline", "inline"}
)


@functools.lru_cache(maxsize=1)
def _matplotlib_installed() -> bool:
    return importlib.util.find_spec("matplotlib") is not None


def _selected_backend() -> str | None:
    """The backend the program selected (lower case), or None while matplotlib picks it on first use."""
    mpl = sys.modules.get("matplotlib")
    if mpl is not None:
        params = mpl.rcParams
        getter = getattr(params, "_get_backend_or_none", None)
        if getter is not None:
            name = getter()
        else:  # older matplotlib: the raw entry, without resolving the automatic choice
            name = dict.__getitem__(params, "backend")
            name = name if isinstance(name, str) else None
        if name:
            return str(name).lower()
    env = os.environ.get("MPLBACKEND", "").strip()
    return env.lower() or None


def _needs_display() -> bool:
    """Whether windows on this system need an X11 or Wayland display (not macOS or Windows)."""
    return os.name == "posix" and sys.platform != "darwin"


def display_problem() -> str | None:
    """Why a matplotlib window cannot open in this process (a phrase), or None when it can.

    Checks, in order: matplotlib installed; the selected backend (``matplotlib.use``, ``MPLBACKEND``)
    is not a non-interactive one (:data:`NON_INTERACTIVE_BACKENDS`); on Linux and other X11/Wayland
    systems, ``DISPLAY`` or ``WAYLAND_DISPLAY`` is set.
    """
    if not _matplotlib_installed():
        return "matplotlib is not installed (pip install radar-avoid-gym[render])"
    backend = _selected_backend()
    if backend is not None and backend in NON_INTERACTIVE_BACKENDS:
        return f"matplotlib's backend is {backend!r}, which is non-interactive"
    if _needs_display() and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "there is no display (DISPLAY and WAYLAND_DISPLAY are unset)"
    return None


def human_render_warning(problem: str) -> str:
    """The warning of a ``"human"`` env that cannot open a window because of ``problem``."""
    return (
        f"render_mode='human' cannot open a window: {problem}; this env draws nothing (render() "
        "returns None and step() skips drawing). Use render_mode='rgb_array' for the frames as arrays "
        "(radar_avoid_gym.render.save_png writes one to a file), or run where a display and an "
        "interactive matplotlib backend are available."
    )


def _caller_stacklevel() -> int:
    """The ``stacklevel`` of the first frame outside gymnasium and this package (the user's call)."""
    import gymnasium

    skip = tuple(
        os.path.dirname(os.path.abspath(str(m.__file__))) + os.sep
        for m in (gymnasium, sys.modules["radar_avoid_gym"])
        if getattr(m, "__file__", None)
    )
    frame: Optional[FrameType] = sys._getframe(1)
    level = 1
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(skip):
        frame, level = frame.f_back, level + 1
    return level


def warn_no_window(problem: str) -> None:
    """Give the ``UserWarning`` of :func:`human_render_warning`, pointing at the user's line."""
    import warnings

    warnings.warn(human_render_warning(problem), UserWarning, stacklevel=_caller_stacklevel())
