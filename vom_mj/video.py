"""Offscreen MP4 of a run: VOM beside the comparison model, rendered by MuJoCo.

MuJoCo picks its OpenGL backend from MUJOCO_GL when it first renders, so rendering runs in a
child process (`python -m vom_mj.video JOB_DIR`) started with the backend that works; a GL
failure there (even a crash) cannot take the run down. `backend()` probes, each in its own short
child process: MUJOCO_GL when it is set (e.g. osmesa where Debian's libosmesa6 is installed),
then EGL (Mesa's libegl-mesa0, present on this machine kind), then OSMesa. With no working
backend, or MUJOCO_GL=disable, the video is skipped with a one-line reason and the run goes on.

Frames: one per `frame_dt` of simulated time (default 1 ms), played at `fps` (default 30, so a
150 ms crash plays in 5 s, 33x slow motion); the camera follows the forced element's mass centre
(the scenario's `camera`: side, front, oblique or top). mediapy writes H.264 with the ffmpeg
binary of the imageio-ffmpeg wheel (no system ffmpeg needed).
"""

from __future__ import annotations

import json
import os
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
          size: tuple[int, int] = (480, 480), distance: float = 1.6) -> str:
    """Render the run in `rec` (reports.Record) to an MP4 at `path`; returns a one-line note
    (what was written, or why the video was skipped). Never raises for GL trouble."""
    from . import comparison as cmp
    from . import model as model_stage

    name, note = backend()
    if name is None:
        return f"video skipped: {note}"
    path = Path(path)
    with tempfile.TemporaryDirectory(prefix="vom-video-") as tmp:
        job = Path(tmp)
        element = rec.drive.element
        xml = model_stage.to_xml(rec.sim.occ, root=element, root_joint="bowman",
                                 forces="reference")
        (job / "vom.xml").write_text(xml)
        time = rec.traj.time
        step = max(1, round(frame_dt / (time[1] - time[0])))
        idx = np.arange(0, len(time), step)
        arrays = {"time": time[idx], "vom": rec.traj.qpos[idx]}
        panels = [{"xml": "vom.xml", "qpos": "vom", "track": f"element{element}", "label": "VOM"}]
        if rec.ctraj is not None:
            spec = cmp.build_spec(rec.csim.p, rec.scenario.timestep)
            spec.compile()
            (job / "cmp.xml").write_text(spec.to_xml())
            arrays["cmp"] = rec.ctraj.qpos[idx]
            panels.append({"xml": "cmp.xml", "qpos": "cmp", "track": "element1",
                           "label": "comparison (HSRI-like)"})
        np.savez(job / "frames.npz", **arrays)
        az, el = VIEWS.get(rec.scenario.camera, VIEWS["side"])
        settings = {"panels": panels, "width": size[0], "height": size[1], "fps": fps,
                    "azimuth": az, "elevation": el, "distance": distance,
                    "out": str(path.resolve()), "progress": progress,
                    "title": rec.scenario.title}
        (job / "settings.json").write_text(json.dumps(settings))
        try:
            proc = subprocess.run([sys.executable, "-m", "vom_mj.video", str(job)],
                                  env=_env(name), timeout=900, check=False,
                                  stderr=None if progress else subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            return "video skipped: rendering took longer than 900 s"
        err = job / "error.txt"
        if proc.returncode != 0 or not path.exists():
            reason = err.read_text().strip().splitlines()[-1] if err.exists() else \
                f"renderer exited with {proc.returncode}"
            path.unlink(missing_ok=True)
            return f"video skipped: rendering failed ({reason})"
    return (f"video: {path.name}, {len(idx)} frames ({frame_dt * 1e3:.3g} ms of simulated time "
            f"each) at {fps} fps, {note}")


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


def render(job: Path) -> None:
    """Child-process entry: render every panel's frames and write the MP4."""
    import imageio_ffmpeg
    import mediapy
    import mujoco
    from tqdm import tqdm

    s = json.loads((job / "settings.json").read_text())
    arrays = np.load(job / "frames.npz")
    times = arrays["time"]
    width, height = s["width"], s["height"]
    panels = []
    total = len(times) * len(s["panels"])
    bar = tqdm(total=total, desc="video", unit="frame", disable=None if s["progress"] else True,
               leave=False, mininterval=0.5)
    for panel in s["panels"]:
        m = mujoco.MjModel.from_xml_path(str(job / panel["xml"]))
        m.vis.global_.offwidth = max(m.vis.global_.offwidth, width)
        m.vis.global_.offheight = max(m.vis.global_.offheight, height)
        d = mujoco.MjData(m)
        body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, panel["track"])
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.azimuth, cam.elevation, cam.distance = s["azimuth"], s["elevation"], s["distance"]
        opt = mujoco.MjvOption()
        opt.sitegroup[:] = 1
        frames = []
        with mujoco.Renderer(m, height, width) as r:
            for k, q in enumerate(arrays[panel["qpos"]]):
                d.qpos[:] = q
                mujoco.mj_fwdPosition(m, d)
                cam.lookat[:] = d.xpos[body]
                r.update_scene(d, camera=cam, scene_option=opt)
                frames.append(_label(r.render(), f"{panel['label']}  t = {times[k] * 1e3:6.1f} ms"))
                bar.update(1)
        panels.append(np.stack(frames))
    bar.close()
    video = np.concatenate(panels, axis=2)
    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    mediapy.write_video(s["out"], video, fps=s["fps"])


if __name__ == "__main__":
    job_dir = Path(sys.argv[1])
    try:
        render(job_dir)
    except BaseException as exc:  # report the reason to the parent, then fail
        (job_dir / "error.txt").write_text(f"{type(exc).__name__}: {exc}\n")
        raise
