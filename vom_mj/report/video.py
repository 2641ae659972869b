"""Offscreen MP4 of a run: VOM beside the comparison model, rendered by MuJoCo.

MuJoCo picks its OpenGL backend from MUJOCO_GL when it first renders, so rendering runs in a
child process (`python -m vom_mj.report.video JOB_DIR`) started with the backend that works; a GL
failure there (even a crash) cannot take the run down. `backend()` probes, each in its own short
child process: MUJOCO_GL when it is set (e.g. osmesa where Debian's libosmesa6 is installed),
then EGL (Mesa's libegl-mesa0, present on this machine kind), then OSMesa. With no working
backend, or MUJOCO_GL=disable, the video is skipped with a one-line reason and the run goes on.

Frames: one per `frame_dt` of simulated time (default 1 ms), played at `fps` (default 30, so a
150 ms crash plays in 5 s, 33x slow motion); the camera follows the forced element's mass centre
(the scenario's `camera`: side, front, oblique or top). mediapy writes H.264 with the ffmpeg
binary of the imageio-ffmpeg wheel (no system ffmpeg needed). Frames are streamed: frame k of
every panel is rendered, put side by side and written to the encoder before frame k + 1, so the
renderer's memory does not grow with the length of the run. The renderer gets only the states
at frame times (`frames.npz`), in a job folder `.video-job-*` made beside the video (for
`vom run`: inside the run's temporary output folder) and removed afterwards; it is killed when
its parent dies (Linux: PR_SET_PDEATHSIG). Progress: a tqdm bar on a terminal, otherwise a line
at the start and one at the end; nothing with progress off.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

CANDIDATES = ("egl", "osmesa")
OFF = ("disable", "disabled", "off", "false", "0")
# azimuth, elevation (deg) of MuJoCo's free camera; MuJoCo world: x forward, y left, z up.
VIEWS = {"side": (90.0, -8.0), "front": (180.0, -8.0), "oblique": (135.0, -30.0),
         "top": (180.0, -88.0)}
_PROBE = """
import mujoco
m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><light pos="0 0 2"/>'
                                   '<geom type="sphere" size=".1"/></worldbody></mujoco>')
d = mujoco.MjData(m)
mujoco.mj_forward(m, d)
with mujoco.Renderer(m, 32, 32) as r:
    r.update_scene(d)
    img = r.render()
assert img.shape == (32, 32, 3) and img.max() > 0
print("ok")
"""
_cache: dict[tuple, tuple[str | None, str]] = {}
JOB_PREFIX = ".video-job-"
PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _env(name: str) -> dict:
    env = dict(os.environ)
    env["MUJOCO_GL"] = name
    env["PYOPENGL_PLATFORM"] = name
    return env


def backend(timeout: float = 90.0) -> tuple[str | None, str]:
    """(the GL backend that renders here, or None; a one-line note saying what was tried)."""
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    key = (requested,)
    if key in _cache:
        return _cache[key]
    if requested in OFF:
        result = (None, f"MUJOCO_GL={requested} disables rendering")
        _cache[key] = result
        return result
    order = ([requested] if requested else []) + [c for c in CANDIDATES if c != requested]
    failures = []
    for name in order:
        try:
            proc = subprocess.run([sys.executable, "-c", _PROBE], env=_env(name), timeout=timeout,
                                  capture_output=True, text=True, check=False)
            if proc.returncode == 0 and "ok" in proc.stdout:
                note = f"rendered with MUJOCO_GL={name}"
                if failures:
                    note += f" ({'; '.join(failures)})"
                _cache[key] = (name, note)
                return _cache[key]
            lines = [ln for ln in (proc.stderr or "").strip().splitlines() if ln.strip()]
            failures.append(f"{name}: {lines[-1][:120] if lines else 'exit ' + str(proc.returncode)}")
        except subprocess.TimeoutExpired:
            failures.append(f"{name}: no answer in {timeout:.0f} s")
    _cache[key] = (None, "no OpenGL backend works here (" + "; ".join(failures) + ")")
    return _cache[key]


def write(rec, path: Path, progress: bool = True, fps: int = 30, frame_dt: float = 1e-3,
          size: tuple[int, int] = (480, 480), distance: float = 1.6,
          staging: Path | None = None, timeout: float | None = None) -> str:
    """Render the run in `rec` (record.Record) to an MP4 at `path`; returns a one-line note
    (what was written, or why the video was skipped). Never raises for GL trouble.

    The renderer's job folder (`.video-job-*`: models, the states at frame times, settings) is
    made in `staging` (default: the folder of `path`, which for `vom run` is the run's temporary
    output folder), so a killed run's leftovers go with that folder; it is removed on return,
    after success or failure. `timeout` (s) defaults to 900 s plus 1 s a frame."""
    name, note = backend()
    if name is None:
        return f"video skipped: {note}"
    path = Path(path)
    where = Path(staging) if staging is not None else path.parent
    where.mkdir(parents=True, exist_ok=True)
    job = Path(tempfile.mkdtemp(prefix=JOB_PREFIX, dir=where))
    try:
        count = prepare_job(rec, job, path, progress=progress, fps=fps, frame_dt=frame_dt,
                            size=size, distance=distance)
        limit = timeout if timeout is not None else 900.0 + 1.0 * count
        try:
            proc = subprocess.run(child_command(job), env=_env(name), timeout=limit,
                                  check=False, stdin=subprocess.DEVNULL,
                                  stdout=subprocess.DEVNULL,
                                  stderr=None if progress else subprocess.DEVNULL)
        except subprocess.TimeoutExpired:  # subprocess.run has killed the renderer
            path.unlink(missing_ok=True)
            return f"video skipped: rendering took longer than {limit:.0f} s"
        err = job / "error.txt"
        if proc.returncode != 0 or not path.exists():
            reason = err.read_text().strip().splitlines()[-1] if err.exists() else \
                f"renderer exited with {proc.returncode}"
            path.unlink(missing_ok=True)
            return f"video skipped: rendering failed ({reason})"
    finally:
        shutil.rmtree(job, ignore_errors=True)
    return (f"video: {path.name}, {count} frames ({frame_dt * 1e3:.3g} ms of simulated time "
            f"each) at {fps} fps, {note}")


def prepare_job(rec, job: Path, path: Path, progress: bool = True, fps: int = 30,
                frame_dt: float = 1e-3, size: tuple[int, int] = (480, 480),
                distance: float = 1.6) -> int:
    """Write the renderer's inputs into `job`: the models' XML, the states at frame times
    (`frames.npz`) and `settings.json` (the video goes to `path`). Returns the frame count."""
    from ..model import mjcf as model_stage
    from ..sim import comparison as cmp

    element = rec.drive.element
    track = f"element{element}"
    if hasattr(rec.sim, "drawing_xml"):   # an occupant in a vehicle: its own tree, drawn whole
        xml, track = rec.sim.drawing_xml(), "vehicle"
        distance = max(distance, 2.4)       # the seated occupant and the interior in frame
    else:
        xml = model_stage.to_xml(rec.sim.occ, root=element, root_joint="bowman",
                                 forces="reference")
    (job / "vom.xml").write_text(xml)
    time = rec.traj.time
    step = max(1, round(frame_dt / (time[1] - time[0])))
    idx = np.arange(0, len(time), step)
    # Only the states at frame times go to the renderer (positions: tens of doubles each).
    arrays = {"time": time[idx], "vom": np.ascontiguousarray(rec.traj.qpos[idx])}
    panels = [{"xml": "vom.xml", "qpos": "vom", "track": track, "label": "VOM"}]
    if rec.ctraj is not None:
        spec = cmp.build_spec(rec.csim.p, rec.scenario.timestep)
        spec.compile()
        (job / "cmp.xml").write_text(spec.to_xml())
        arrays["cmp"] = np.ascontiguousarray(rec.ctraj.qpos[idx])
        panels.append({"xml": "cmp.xml", "qpos": "cmp", "track": "element1",
                       "label": "comparison (HSRI-like)"})
    np.savez(job / "frames.npz", **arrays)
    az, el = VIEWS.get(rec.scenario.camera, VIEWS["side"])
    settings = {"panels": panels, "width": size[0], "height": size[1], "fps": fps,
                "azimuth": az, "elevation": el, "distance": distance,
                "out": str(Path(path).resolve()), "progress": progress,
                "title": rec.scenario.title}
    (job / "settings.json").write_text(json.dumps(settings))
    return len(idx)


def child_command(job: Path) -> list[str]:
    """The renderer's command line: the job folder and this process's id (the renderer
    exits at once if its parent is already gone, and is killed when the parent dies)."""
    return [sys.executable, "-m", "vom_mj.report.video", str(job), str(os.getpid())]


def die_with_parent(parent: int | None) -> None:
    """In the renderer: ask Linux to SIGKILL this process when its parent dies
    (prctl PR_SET_PDEATHSIG), then exit if the parent is already gone (died before the
    request; we were re-parented). Elsewhere than Linux: only the second check."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if parent is not None and os.getppid() != parent:
        os._exit(3)


def _label(img: np.ndarray, text: str) -> np.ndarray:
    """Burn a short label into the top-left corner (Pillow ships with mediapy); unchanged
    when Pillow is missing."""
    try:
        from PIL import Image, ImageDraw
    except ImportError:
        return img
    im = Image.fromarray(img)
    draw = ImageDraw.Draw(im)
    draw.rectangle([0, 0, 8 * len(text) + 8, 16], fill=(0, 0, 0))
    draw.text((4, 2), text, fill=(255, 255, 255))
    return np.asarray(im)


class _Panel:
    """One panel's model, state, camera and offscreen renderer; `frame(k)` is image k."""

    def __init__(self, job: Path, panel: dict, s: dict, qpos: np.ndarray, times: np.ndarray):
        import mujoco

        self.mujoco = mujoco
        m = mujoco.MjModel.from_xml_path(str(job / panel["xml"]))
        m.vis.global_.offwidth = max(m.vis.global_.offwidth, s["width"])
        m.vis.global_.offheight = max(m.vis.global_.offheight, s["height"])
        self.m, self.d = m, mujoco.MjData(m)
        self.body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, panel["track"])
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.azimuth, self.cam.elevation = s["azimuth"], s["elevation"]
        self.cam.distance = s["distance"]
        self.opt = mujoco.MjvOption()
        self.opt.sitegroup[:] = 1
        self.qpos, self.times, self.label = qpos, times, panel["label"]
        self.renderer = mujoco.Renderer(m, s["height"], s["width"])

    def frame(self, k: int) -> np.ndarray:
        self.d.qpos[:] = self.qpos[k]
        self.mujoco.mj_fwdPosition(self.m, self.d)
        self.cam.lookat[:] = self.d.xpos[self.body]
        self.renderer.update_scene(self.d, camera=self.cam, scene_option=self.opt)
        return _label(self.renderer.render(), f"{self.label}  t = {self.times[k] * 1e3:6.1f} ms")

    def close(self) -> None:
        self.renderer.close()


def frames(job: Path):
    """The video's frames, one at a time: frame k of every panel, side by side. Nothing is
    kept between frames, so memory does not grow with the number of frames."""
    s = json.loads((job / "settings.json").read_text())
    with np.load(job / "frames.npz") as arrays:
        times = np.array(arrays["time"])
        qpos = {p["qpos"]: np.array(arrays[p["qpos"]]) for p in s["panels"]}
    panels = []
    try:
        for panel in s["panels"]:
            panels.append(_Panel(job, panel, s, qpos[panel["qpos"]], times))
        for k in range(len(times)):
            yield np.concatenate([p.frame(k) for p in panels], axis=1)
    finally:
        for p in panels:
            p.close()


class _Progress:
    """A tqdm bar on a terminal; on a pipe or file, one line at the start and one at the end;
    nothing when progress is off."""

    def __init__(self, total: int, on: bool, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.on, self.total, self.bar = on, total, None
        self.start = _now()
        if not on:
            return
        if _isatty(self.stream):
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc="video", unit="frame", leave=False,
                            mininterval=0.5, file=self.stream)
        else:
            print(f"video: rendering {total} frames", file=self.stream, flush=True)

    def update(self) -> None:
        if self.bar is not None:
            self.bar.update(1)

    def close(self, done: bool) -> None:
        if self.bar is not None:
            self.bar.close()
        elif self.on and done:
            print(f"video: done in {_now() - self.start:.1f} s", file=self.stream, flush=True)


def _now() -> float:
    import time

    return time.perf_counter()


def _isatty(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False


def render(job: Path, writer=None) -> None:
    """Child-process entry: render the frames one by one and stream each to the encoder
    (mediapy.VideoWriter over imageio-ffmpeg's ffmpeg; `writer`, a context manager with
    `add_image`, replaces it in tests)."""
    s = json.loads((job / "settings.json").read_text())
    with np.load(job / "frames.npz") as arrays:
        count = len(arrays["time"])
    shape = (s["height"], s["width"] * len(s["panels"]))
    if writer is None:
        import imageio_ffmpeg
        import mediapy

        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
        writer = mediapy.VideoWriter(s["out"], shape, fps=s["fps"])
    bar = _Progress(count, bool(s["progress"]))
    done = False
    try:
        images = frames(job)
        try:
            with writer as w:
                for image in images:
                    w.add_image(image)
                    bar.update()
        finally:
            images.close()
        done = True
    finally:
        bar.close(done)


if __name__ == "__main__":
    job_dir = Path(sys.argv[1])
    die_with_parent(int(sys.argv[2]) if len(sys.argv) > 2 else None)
    try:
        render(job_dir)
    except BaseException as exc:  # report the reason to the parent, then fail
        (job_dir / "error.txt").write_text(f"{type(exc).__name__}: {exc}\n")
        raise
