"""Animations of a run: GIF (Pillow) or MP4 (the ffmpeg binary of imageio-ffmpeg).

``macroswarm render RUN_DIR (--gif FILE | --mp4 FILE) [--force] [--fps F] [--replica B]
[--colour-by OUTPUT] [--trail S] [--size PX] [--max-frames K]`` draws every frame with
matplotlib (Agg) from the same data the viewer gets (:func:`~.bundle.run_bundle`, decimated
past a byte budget) and hands it to the encoder as soon as it is drawn. An MP4 is streamed
to ffmpeg (memory bounded by one frame); a GIF's frames are kept by Pillow as 8-bit palette
images (one byte a pixel) until the file is written. The file appears whole or not at all
(a temporary name, renamed at the end); an existing one is replaced only with ``--force``.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ...files import atomic
from .bundle import MISSING_BOOL, MISSING_INT, run_bundle, unpack
from .cli import check_file, stopped
from .run import ViewerError, describe_run

MAX_TRAIL_POINTS = 200_000
"""At most this many trail points a frame (devices are thinned past it)."""

FPS = (0.01, 1000.0)
"""The frame rates ``--fps`` takes (a GIF stores each frame's delay in hundredths of a second)."""
SIZE = (64, 4096)
"""The frame sizes ``--size`` takes, pixels (a frame is drawn in memory: 64 MiB at 4096)."""
PLAIN_EVERY = 10.0
"""Seconds between two progress lines when the stream is not a terminal."""


def _colours(header: dict, arrays: dict, name: str | None, b: int) -> tuple[Any, Any]:
    """``(colour of (frame, device) → RGBA (F, N, 4) or a callable, legend entries)``."""
    from matplotlib import colormaps

    f_count, _, n, _ = arrays["positions"].shape
    if name is None or name == "id":
        rgba = colormaps["turbo"](np.linspace(0, 1, n))
        return (lambda f: rgba), ("id", 0, n - 1)
    meta = {f["name"]: f for f in header["fields"]}
    if name not in meta:
        have = ", ".join(["id", *meta]) or "id"
        raise ViewerError(f"--colour-by {name!r}: not recorded in this run; recorded: {have}")
    f = meta[name]
    data = arrays[f"field:{name}"]
    grey = np.array([0.67, 0.67, 0.67, 1.0])

    def values(fr: int) -> np.ndarray:
        return data[b] if f["static"] else data[fr, b]

    if f["kind"] == "numeric":
        lo, hi = f.get("range", [0.0, 1.0])
        cmap = colormaps["viridis"]

        def num(fr: int) -> np.ndarray:
            v = values(fr).astype(float)
            out = cmap((v - lo) / (hi - lo) if hi > lo else np.zeros_like(v))
            out[~np.isfinite(v)] = grey
            return out

        return num, (name, lo, hi)
    tab = colormaps["tab20"](np.arange(20))
    if f["kind"] == "bool":

        def boolean(fr: int) -> np.ndarray:
            v = values(fr)
            out = np.where((v == 1)[:, None], tab[6], tab[0])
            out[v == MISSING_BOOL] = grey
            return out

        return boolean, (name, "false", "true")
    cats = np.asarray(f.get("categories", []))
    pal = tab if len(cats) <= 20 else colormaps["turbo"](np.linspace(0, 1, max(len(cats), 1)))

    def category(fr: int) -> np.ndarray:
        v = values(fr)
        k = np.searchsorted(cats, v).clip(0, max(len(cats) - 1, 0))
        out = pal[k % len(pal)] if len(cats) else np.tile(grey, (len(v), 1))
        out[v == MISSING_INT] = grey
        return out

    return category, (name, "categories", len(cats))


def _frames(
    header: dict,
    arrays: dict,
    *,
    replica: int,
    colour_by: str | None,
    trail: float,
    size: int,
    keep: np.ndarray,
) -> Iterator[np.ndarray]:
    """Yield the frames as ``(H, W, 3)`` uint8 images."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    pos, alive, times = (
        arrays["positions"][:, replica],
        arrays["alive"][:, replica],
        arrays["times"],
    )
    n = pos.shape[1]
    colour, legend = _colours(header, arrays, colour_by, replica)
    dpi = 100
    fig = Figure(figsize=(size / dpi, size / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.09, 0.07, 0.88, 0.86))
    lo, hi = pos.reshape(-1, 2).min(axis=0), pos.reshape(-1, 2).max(axis=0)
    pad = max(float((hi - lo).max()), 1.0) * 0.05
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    for o in (header.get("obstacles") or [[]] * (replica + 1))[replica]:
        ax.add_patch(Circle((o[0], o[1]), o[2], color="0.6", alpha=0.6, lw=0))
    for gname, g in (header.get("goals") or {}).items():
        ax.plot([g[0]], [g[1]], marker="D", color="#1a9850", ms=8)
        ax.annotate(gname, (g[0], g[1]), xytext=(6, 6), textcoords="offset points")
    alarms = np.asarray((header.get("alarms") or [[]] * (replica + 1))[replica]).reshape(-1, 3)
    alarm_art = ax.scatter([], [], marker="x", color="#d00000", s=40, zorder=3)
    dot = 30 if n <= 200 else 10 if n <= 2000 else 2
    sc = ax.scatter(pos[0, :, 0], pos[0, :, 1], s=dot, lw=0, zorder=4)
    leaders = header.get("leaders") or []
    leader = leaders[replica] if len(leaders) > replica else header.get("leader")
    ring = ax.scatter([], [], s=dot * 4, facecolors="none", edgecolors="#e6a700", lw=2, zorder=5)
    trails = LineCollection([], lw=0.8, alpha=0.5, zorder=2)
    ax.add_collection(trails)
    ends = [f"{v:.4g}" if isinstance(v, float) else str(v) for v in legend[1:]]
    what = legend[0] if legend[0] == "id" else f"{legend[0]}: {ends[0]} … {ends[1]}"
    title = ax.set_title("")
    step = max(1, int(np.ceil(n * max(2, len(times)) / MAX_TRAIL_POINTS)))
    for fr in keep:
        rgba = colour(fr).copy()
        rgba[~alive[fr].astype(bool), 3] = 0.25
        sc.set_offsets(pos[fr])
        sc.set_facecolors(rgba)
        if leader is not None and 0 <= leader < n:
            ring.set_offsets(pos[fr, leader : leader + 1])
        if len(alarms):
            alarm_art.set_offsets(alarms[alarms[:, 2] <= times[fr], :2].reshape(-1, 2))
        if trail > 0:
            f0 = int(np.searchsorted(times, times[fr] - trail))
            seg = np.swapaxes(pos[f0 : fr + 1, ::step], 0, 1)  # (N', L, 2)
            trails.set_segments(list(seg) if seg.shape[1] > 1 else [])
            trails.set_colors(rgba[::step])
        title.set_text(f"{header.get('title', '')}\nt = {times[fr]:g} s · colour: {what}")
        canvas.draw()
        yield np.asarray(canvas.buffer_rgba())[..., :3].copy()


def _check_name(out: Path, fmt: str | None) -> str:
    """The format (``gif`` / ``mp4``) of ``out``; ``fmt``: the one its option asked for."""
    kind = out.suffix.lower()[1:]
    if fmt is None:
        if kind not in ("gif", "mp4"):
            raise ViewerError(f"{str(out)!r}: the animation's name must end in .gif or .mp4")
        return kind
    if fmt not in ("gif", "mp4"):
        raise ViewerError(f"format {fmt!r}: must be gif or mp4")
    if kind == fmt:
        return fmt
    right = out.with_suffix(f".{fmt}").name
    if kind in ("gif", "mp4"):
        article = "an" if kind == "mp4" else "a"
        raise ViewerError(
            f"--{fmt} {str(out)!r}: the extension .{kind} does not match the format "
            f"{fmt.upper()}; name it {right!r}, or use --{kind} {str(out)!r} for "
            f"{article} {kind.upper()}"
        )
    raise ViewerError(
        f"--{fmt} {str(out)!r}: the animation's name must end in .gif or .mp4, for --{fmt} in "
        f".{fmt} (e.g. {right!r})"
    )


def _check_numbers(fps: float, size: int, max_frames: int, trail: float) -> None:
    """Each option's value against its range (NaN is never in one)."""
    if not FPS[0] <= fps <= FPS[1]:
        raise ViewerError(
            f"--fps {fps:g}: must be a number of frames per second from {FPS[0]:g} to {FPS[1]:g}"
        )
    if not SIZE[0] <= size <= SIZE[1]:
        raise ViewerError(
            f"--size {size}: must be a whole number of pixels from {SIZE[0]} to {SIZE[1]}"
        )
    if not max_frames >= 1:
        raise ViewerError(f"--max-frames {max_frames}: must be a whole number >= 1")
    if not trail >= 0:
        raise ViewerError(
            f"--trail {trail:g}: must be a number of seconds >= 0 (0: no trail, inf: the whole "
            "path)"
        )


class _Progress:
    """``tick(k)`` after frame ``k`` of ``total``: a bar redrawn in place on a terminal,
    elsewhere a plain line at the start, every :data:`PLAIN_EVERY` seconds and at the end."""

    def __init__(self, stream: TextIO | None, total: int, name: str) -> None:
        self.stream, self.total = stream, total
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.start = self.shown = time.monotonic()
        self.open = False  # a bar is on the line
        if stream is not None and not self.tty:
            self._print(f"render: {total} frames to {name}")

    def _print(self, text: str, end: str = "\n") -> None:
        if self.stream is not None:
            print(text, end=end, file=self.stream, flush=True)

    def tick(self, k: int) -> None:
        now = time.monotonic()
        every = 0.3 if self.tty else PLAIN_EVERY
        if self.stream is None or (k < self.total and now - self.shown < every):
            return
        self.shown = now
        if self.tty:
            bar = "#" * int(30 * k / self.total)
            self._print(f"\rrender: [{bar:<30}] {k}/{self.total} frames", end="")
            self.open = True
            if k == self.total:
                self.end()
        else:
            done = "done, " if k == self.total else ""
            self._print(f"render: {done}{k}/{self.total} frames in {now - self.start:.0f} s")

    def end(self) -> None:
        """End the bar's line (on a terminal, when one is drawn)."""
        if self.open:
            self._print("")
            self.open = False


def render(
    run_dir: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    fmt: str | None = None,
    force: bool = False,
    fps: float = 20.0,
    replica: int = 0,
    colour_by: str | None = None,
    trail: float = 0.0,
    size: int = 640,
    max_frames: int = 600,
    progress: TextIO | None = None,
) -> dict[str, Any]:
    """Write an animation of a run; the format follows ``out``'s suffix (``.gif`` / ``.mp4``).

    Args:
        run_dir: a run folder.
        out: the file to write (atomically: a temporary name, renamed when complete).
        fmt: ``gif`` or ``mp4``, the format asked for (``out`` must end in it); None: the
            one ``out``'s suffix names.
        force: replace ``out`` if it exists (else an existing ``out`` is refused).
        fps: frames per second of the animation.
        replica: which replica.
        colour_by: ``id`` (default) or a recorded output (``name``, ``name_x``, ``|name|``).
        trail: seconds of path drawn behind each device (0: none).
        size: width and height in pixels (a multiple of 16 for MP4).
        max_frames: at most this many frames (evenly spaced over the run, the last kept).
        progress: where to show the progress (None: nowhere): a bar on a terminal, else a
            few plain lines.
    Returns:
        ``{"path", "frames", "size": (W, H)}``.
    """
    if not str(out).strip():
        raise ViewerError(f"--{fmt or 'gif'} '': give a file name (ending in .gif or .mp4)")
    out = Path(out).expanduser()
    kind = _check_name(out, fmt)
    check_file(f"--{kind}", out, force)
    _check_numbers(fps, size, max_frames, trail)
    if kind == "mp4":
        size = max(64, (size // 16) * 16)
    info = describe_run(run_dir)
    if not 0 <= replica < info.replicas:
        raise ViewerError(f"--replica {replica}: this run has replicas 0..{info.replicas - 1}")
    header, arrays = unpack(run_bundle(info))
    f_count = arrays["positions"].shape[0]
    keep = np.unique(np.linspace(0, f_count - 1, min(max_frames, f_count)).round().astype(int))
    frames = _frames(
        header, arrays, replica=replica, colour_by=colour_by, trail=trail, size=size, keep=keep
    )
    first = next(frames)  # any bad --colour-by is raised here, before a file exists
    shown = _Progress(progress, len(keep), str(out))

    def all_frames() -> Iterator[np.ndarray]:
        yield first
        shown.tick(1)
        for k, img in enumerate(frames, start=2):
            yield img
            shown.tick(k)

    try:
        with atomic(out) as tmp:
            if kind == "mp4":
                _write_mp4(tmp, all_frames(), first.shape, fps)
            else:
                _write_gif(tmp, all_frames(), fps)
    finally:
        shown.end()
    return {"path": str(out), "frames": len(keep), "size": (first.shape[1], first.shape[0])}


def _write_mp4(path: Path, frames: Iterator[np.ndarray], shape: tuple, fps: float) -> None:
    try:
        import imageio_ffmpeg
    except ImportError:
        raise ViewerError("MP4 needs imageio-ffmpeg: pip install 'macroswarm[view]'") from None
    h, w = shape[:2]
    writer = imageio_ffmpeg.write_frames(
        str(path), (w, h), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
        macro_block_size=16, output_params=["-f", "mp4"],
    )  # fmt: skip
    writer.send(None)
    try:
        for img in frames:
            writer.send(np.ascontiguousarray(img))
    finally:
        writer.close()


def _write_gif(path: Path, frames: Iterator[np.ndarray], fps: float) -> None:
    from PIL import Image

    def images() -> Iterator[Any]:
        for img in frames:
            yield Image.fromarray(img).quantize(colors=255, method=Image.Quantize.MEDIANCUT)

    it = images()
    head = next(it)
    head.save(
        path, format="GIF", save_all=True, append_images=it, duration=round(1000 / fps), loop=0
    )


def add_parser(subparsers: Any) -> Any:
    """Add ``render`` to the ``macroswarm`` sub-commands."""
    p = subparsers.add_parser(
        "render",
        help="write an animation (GIF or MP4) of a finished run",
        description="Write an animation of a finished run, frame by frame.",
    )
    configure(p)
    return p


def configure(p: Any) -> None:
    """The ``render`` arguments, on any parser."""
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (`macroswarm run --out`)")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--gif", metavar="FILE", help="write a GIF (FILE must end in .gif)")
    g.add_argument("--mp4", metavar="FILE", help="write an MP4, H.264 (FILE must end in .mp4)")
    p.add_argument("--force", action="store_true", help="replace FILE if it exists")
    p.add_argument(
        "--fps",
        type=float,
        default=20.0,
        help=f"frames per second, {FPS[0]:g} to {FPS[1]:g} (default 20)",
    )
    p.add_argument("--replica", type=int, default=0, help="which replica (default 0)")
    p.add_argument("--colour-by", default=None, metavar="OUTPUT", help="id or a recorded output")
    p.add_argument(
        "--trail", type=float, default=0.0, metavar="S", help="trail length, s (>= 0; inf: all)"
    )
    p.add_argument(
        "--size",
        type=int,
        default=640,
        metavar="PX",
        help=f"width = height, pixels, {SIZE[0]} to {SIZE[1]} (default 640)",
    )
    p.add_argument(
        "--max-frames", type=int, default=600, help="at most this many frames, >= 1 (default 600)"
    )


def main(args: Any) -> int:
    """Run ``render`` with parsed arguments; return the exit status."""
    try:
        r = render(
            args.run_dir,
            args.gif if args.gif is not None else args.mp4,
            fmt="gif" if args.gif is not None else "mp4",
            force=args.force,
            fps=args.fps,
            replica=args.replica,
            colour_by=args.colour_by,
            trail=args.trail,
            size=args.size,
            max_frames=args.max_frames,
            progress=sys.stderr,
        )
    except ViewerError as e:
        print(f"macroswarm render: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        name, status = stopped(e)
        how = f"terminated ({name})" if name else "interrupted"
        print(f"macroswarm render: {how}; nothing written", file=sys.stderr)
        return status
    print(f"wrote {r['path']}: {r['frames']} frames, {r['size'][0]}x{r['size'][1]}")
    return 0
