"""Animations of runs for slides and papers: GIF (Pillow) or MP4 (ffmpeg), via matplotlib.

MP4 needs an ffmpeg: imageio-ffmpeg's bundled binary (``pip install ".[view]"`` in a clone)
or one on PATH (:func:`find_ffmpeg`).

The crane is drawn as in the browser view (mast, slewing jib, trolley, rope, payload and
target; end-stop buffers where the scenario has them, a slack rope as a dashed sagging
curve), beside the swing angles with a moving time cursor.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from .data import COLORS, COUNTER_JIB, TOWER_TOP, ViewRun, scene_geometry, slack_rope_curve

FORMATS = (".gif", ".mp4")


MAX_FPS = 240.0  # frames per second of an animation; more is not a rate anyone can see
MAX_FRAMES = 100_000  # frames drawn; each is a full figure


def animate_runs(
    runs: Sequence[ViewRun],
    out: Path,
    fps: float = 15.0,
    max_frames: int = 300,
    title: str = "",
) -> Path:
    """Write an animation of ``runs`` to ``out`` (``.gif`` or ``.mp4``); return ``out``.

    Parameters
    ----------
    runs
        Runs drawn overlaid, one colour each.
    out
        The file to write; written under a temporary name beside it, then moved, so a
        failed or interrupted write never leaves a half file under this name.
    fps
        Frames per second of the animation.  At most ``max_frames`` frames are drawn: a
        longer run plays faster than real time, and the title says how much faster.
    max_frames
        Upper bound on the number of frames (keeps files and drawing time small).
    title
        Figure title; the run names by default.

    Raises
    ------
    InputError
        For an unknown extension, ``.mp4`` without an ffmpeg (:func:`find_ffmpeg`), or bad
        ``fps``/``max_frames``.
    """
    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        raise InputError("--out", f"must end in .gif or .mp4, got {out.name!r}", "command line")
    if not (math.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise InputError("--fps", f"must be in (0, {MAX_FPS:g}], got {fps:g}", "command line")
    if not 2 <= max_frames <= MAX_FRAMES:
        raise InputError(
            "--max-frames", f"must be in [2, {MAX_FRAMES}], got {max_frames}", "command line"
        )
    ffmpeg = find_ffmpeg() if suffix == ".mp4" else None
    if suffix == ".mp4" and ffmpeg is None:
        raise InputError("--out", NO_FFMPEG, "command line")
    if not runs:
        raise InputError("runs", "give at least one run to animate")

    # 50 samples per second are plenty for lines drawn at 20 frames per second
    runs = [r.downsample(max(50.0, 2.0 * fps)) for r in runs]
    t0 = min(float(r.t[0]) for r in runs)
    t1 = max(r.duration for r in runs)
    n = max(2, min(max_frames, math.ceil((t1 - t0) * fps) + 1))
    times = np.linspace(t0, t1, n)
    rate = (t1 - t0) / ((n - 1) / fps) if n > 1 else 1.0
    scene = CraneFigure(runs, title or ", ".join(r.name for r in runs), (t0, t1))
    speed = f" (×{rate:.2g} speed)" if rate > 1.05 else ""

    def frames() -> Iterator[np.ndarray]:
        for now in times:
            yield scene.frame(float(now), speed)

    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{out.stem}-", suffix=suffix, dir=out.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        if suffix == ".gif":
            _write_gif(tmp, frames(), fps)
        else:
            assert ffmpeg is not None
            _write_mp4(tmp, frames(), fps, ffmpeg)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it private; a result file is not
        os.replace(tmp, out)
    finally:
        scene.close()
        tmp.unlink(missing_ok=True)
    return out


NO_FFMPEG = (
    'writing .mp4 needs ffmpeg: pip install "imageio-ffmpeg>=0.5" (which '
    "brings its own ffmpeg), or install ffmpeg on PATH (Debian/Ubuntu: apt install ffmpeg; "
    "macOS: brew install ffmpeg); or write a .gif"
)


def find_ffmpeg() -> str | None:
    """The ffmpeg to write MP4s with: imageio-ffmpeg's bundled binary, else one on PATH.

    imageio-ffmpeg (the ``view`` extra) ships a static ffmpeg with libx264 in its wheel, so
    no system install is needed; ``IMAGEIO_FFMPEG_EXE`` chooses another.  None if neither.
    """
    try:
        import imageio_ffmpeg
    except ImportError:
        return shutil.which("ffmpeg")
    try:
        return str(imageio_ffmpeg.get_ffmpeg_exe())
    except RuntimeError:  # no binary for this platform in the wheel
        return shutil.which("ffmpeg")


class CraneFigure:
    """The animation's figure: the crane in 3-D beside the swing angles and the trolley force.

    Drawn once; each :meth:`frame` redraws only what moves (the crane, the time cursor and
    the clock) over the cached background.  ``jibsway animate`` and the gym environment's
    ``render_mode="rgb_array"`` draw with it.

    Parameters
    ----------
    runs
        Runs drawn overlaid, one colour each.
    title
        The figure's title.
    t_range
        The time axis of the two panels [s].
    geometry
        The scene box (:func:`~jibsway.view.data.scene_geometry`); default the runs'.
    """

    def __init__(
        self,
        runs: Sequence[ViewRun],
        title: str,
        t_range: tuple[float, float],
        geometry: dict[str, float] | None = None,
    ) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        self._plt = plt
        geo = geometry if geometry is not None else scene_geometry(runs)
        self.geo = geo
        fig = plt.figure(figsize=(9.6, 4.8), dpi=80)
        self.fig = fig
        grid = fig.add_gridspec(2, 2, width_ratios=[1.25, 1])
        ax3 = fig.add_subplot(grid[:, 0], projection="3d")
        axs = fig.add_subplot(grid[0, 1])
        axi = fig.add_subplot(grid[1, 1], sharex=axs)
        ax3.set_xlim(geo["x0"], geo["x1"])
        ax3.set_ylim(geo["y0"], geo["y1"])
        ax3.set_zlim(geo["z0"], geo["z1"])
        spans = [geo["x1"] - geo["x0"], geo["y1"] - geo["y0"], geo["z1"] - geo["z0"]]
        ax3.set_box_aspect(spans)
        ax3.set_xlabel("x [m]")
        ax3.set_ylabel("y [m]")
        ax3.set_zlabel("z [m]")
        ax3.locator_params(nbins=4)  # fewer ticks: the default crowds a small 3-D box
        mid = math.atan2(0.5 * (geo["y0"] + geo["y1"]), 0.5 * (geo["x0"] + geo["x1"]))
        ax3.view_init(elev=22, azim=math.degrees(mid) - 63)  # as the browser view's camera
        ax3.plot([0, 0], [0, 0], [-geo["depth"], TOWER_TOP], color="#555555", lw=3)
        targets = [tp for tp in (r.target_position() for r in runs) if tp is not None]
        same = targets and all(np.allclose(targets[0], o) for o in targets)
        for tp in targets[:1] if same else targets:
            ax3.scatter([tp[0]], [tp[1]], [tp[2]], marker="D", facecolors="none", edgecolors="k")
        self._artists: list[dict[str, Any]] = []
        self._curves: list[tuple[Any, Any, Any]] = []
        for k, run in enumerate(runs):
            color = COLORS[k % len(COLORS)]
            art = {
                "jib": ax3.plot([], [], [], color=color, lw=2)[0],
                "rope": ax3.plot([], [], [], color="#333333", lw=1)[0],
                "ball": ax3.plot([], [], [], "o", color=color, ms=7)[0],
                "trail": ax3.plot([], [], [], ":", color=color, lw=1)[0],
            }
            if run.trolley_stops is not None:  # open squares on the jib at x_min, x_max
                art["trolley_stops"] = ax3.plot([], [], [], "s", mfc="none", mec="k", ms=5)[0]
            if run.rope_stops is not None:  # crosses on the rope's line at l_min, l_max
                art["rope_stops"] = ax3.plot([], [], [], "x", color="k", ms=5)[0]
            self._artists.append(art)
            self._curves.append(
                (
                    axs.plot([], [], color=color, lw=1, label=f"{run.name} θ1")[0],
                    axs.plot([], [], "--", color=color, lw=1)[0],
                    axi.plot([], [], color=color, lw=1, label=run.name)[0],
                )
            )
        axs.set_ylabel("swing θ1 —, θ2 -- [deg]")
        axi.set_ylabel("trolley force Fx [N]")
        axi.set_xlabel("time t [s]")
        axs.set_xlim(*t_range)
        for a in (axs, axi):
            a.grid(True, alpha=0.3)
        axi.legend(loc="best", fontsize=8)
        self._panels = (axs, axi)
        self._cursors = [a.axvline(t_range[0], color="#c00000", lw=1) for a in (axs, axi)]
        fig.suptitle(title)
        self._clock = fig.text(0.01, 0.97, "", fontsize=10, family="monospace", va="top")
        fig.tight_layout()
        self._moving = [a for art in self._artists for a in art.values()]
        self._moving += [*self._cursors, self._clock]
        for a in self._moving:
            a.set_animated(True)  # left out of the full draw: the background is drawn once
        self.set_runs(runs)

    def set_runs(self, runs: Sequence[ViewRun]) -> None:
        """Draw ``runs`` (the same number as at the start) and redraw the background.

        The environment calls it as its episode grows; an animation once.
        """
        self._cache: list[dict[str, Any]] = [
            {
                "p": run.payload(),
                "tr": run.trolley(),
                "a": run.q[:, 0],
                "l": run.q[:, 2],
                "t": run.t,
                "slack": run.slack(),
                "tstops": run.trolley_stops,
                "rstops": run.rope_stop_positions(),
            }
            for run in runs
        ]
        for (th1, th2, fx), run in zip(self._curves, runs, strict=True):
            th1.set_data(run.t, np.degrees(run.q[:, 3]))
            th2.set_data(run.t, np.degrees(run.q[:, 4]))
            fx.set_data(run.t, run.u[:, 1])
        for a in self._panels:
            a.relim()
            a.autoscale_view(scalex=False)
        self.fig.canvas.draw()
        self._background = self.fig.canvas.copy_from_bbox(self.fig.bbox)  # type: ignore[attr-defined]

    def frame(self, now: float, note: str = "") -> np.ndarray:
        """The RGB frame (height, width, 3) at time ``now``; ``note`` follows the clock."""
        geo = self.geo
        for art, c in zip(self._artists, self._cache, strict=True):
            i = int(np.clip(np.searchsorted(c["t"], now), 0, c["t"].size - 1))
            ca, sa = math.cos(c["a"][i]), math.sin(c["a"][i])
            L = geo["jib"]
            cx, cy = -COUNTER_JIB * L * ca, -COUNTER_JIB * L * sa
            art["jib"].set_data_3d([cx, L * ca, 0, cx], [cy, L * sa, 0, cy], [0, 0, TOWER_TOP, 0])
            p, tr = c["p"], c["tr"]
            if c["slack"][i]:
                curve = slack_rope_curve(tr[i], p[i], float(c["l"][i]), np.array([ca, sa, 0.0]))
                art["rope"].set_data_3d(curve[:, 0], curve[:, 1], curve[:, 2])
                art["rope"].set_linestyle("--")
            else:
                art["rope"].set_data_3d([tr[i, 0], p[i, 0]], [tr[i, 1], p[i, 1]], [0, p[i, 2]])
                art["rope"].set_linestyle("-")
            if "trolley_stops" in art and c["tstops"] is not None:
                lo, hi = c["tstops"]
                art["trolley_stops"].set_data_3d([lo * ca, hi * ca], [lo * sa, hi * sa], [0, 0])
            if "rope_stops" in art and c["rstops"] is not None:
                st = c["rstops"][i]
                art["rope_stops"].set_data_3d(st[:, 0], st[:, 1], st[:, 2])
            art["ball"].set_data_3d([p[i, 0]], [p[i, 1]], [p[i, 2]])
            art["trail"].set_data_3d(p[: i + 1, 0], p[: i + 1, 1], p[: i + 1, 2])
        for cur in self._cursors:
            cur.set_xdata([now, now])
        self._clock.set_text(f"t = {now:5.2f} s{note}")
        canvas = self.fig.canvas
        canvas.restore_region(self._background)  # type: ignore[attr-defined]
        for a in self._moving:
            (a.axes or self.fig).draw_artist(a)
        return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()  # type: ignore[attr-defined]

    def close(self) -> None:
        """Free the figure."""
        self._plt.close(self.fig)


def _write_gif(path: Path, frames: Iterator[np.ndarray], fps: float) -> None:
    """A looping GIF through Pillow."""
    from PIL import Image

    # one palette for all frames: Pillow then stores only what changed between frames,
    # which keeps a 300-frame GIF at a few MB instead of tens
    it = iter(frames)
    first = Image.fromarray(next(it)).quantize(colors=255, method=Image.Quantize.MAXCOVERAGE)
    images = [first]
    images += [Image.fromarray(f).quantize(palette=first, dither=Image.Dither.NONE) for f in it]
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=round(1000.0 / fps),
        loop=0,
        optimize=False,
    )


def _write_mp4(path: Path, frames: Iterator[np.ndarray], fps: float, ffmpeg: str) -> None:
    """An H.264 MP4 through ``ffmpeg``, fed raw RGB frames on stdin."""
    import subprocess

    first = next(frames)
    h, w = first.shape[:2]
    cmd = [
        ffmpeg, "-y", "-loglevel", "error",
        "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-",
        "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",  # yuv420p needs even sizes
        "-c:v", "libx264", "-pix_fmt", "yuv420p", "-f", "mp4", str(path),
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdin is not None
    try:
        proc.stdin.write(first.tobytes())
        for f in frames:
            proc.stdin.write(f.tobytes())
        proc.stdin.close()
    except BrokenPipeError:
        pass  # ffmpeg stopped early; its message is reported below
    err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
    if proc.wait() != 0:
        raise OSError(f"ffmpeg failed: {err.strip() or 'exit status ' + str(proc.returncode)}")
