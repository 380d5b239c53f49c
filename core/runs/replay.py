"""``landing replay``: one evaluation landing of a run's agent as a video a person can watch.

The trial is flown again as :func:`landing.runs.rundata.record_trajectories` flies the report's
trajectories (noiseless, the final evaluation's trial streams: trial k is the k-th of them), its
vehicle pose and platform position are put into a MuJoCo scene of one environment (the run's
body) and drawn offscreen by :class:`landing.learning.gym_envs.ChaseRenderer`; the set-points
(roll, pitch, v_z), the time and the distance to the platform are drawn over each frame
(Pillow). ``.gif`` is written with Pillow; ``.mp4`` (H.264) with imageio's ffmpeg (``pip install
'landing[render]'``)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError, MissingDependencyError

__all__ = ["replay"]


def _overlay(frame: np.ndarray, lines: list[str], roll: float, pitch: float, limit: float) -> np.ndarray:
    from PIL import Image, ImageDraw

    img = Image.fromarray(frame)
    d = ImageDraw.Draw(img)
    d.rectangle([4, 4, 232, 8 + 14 * len(lines)], fill=(0, 0, 0))
    for i, text in enumerate(lines):
        d.text((8, 6 + 14 * i), text, fill=(255, 255, 255))
    # the attitude set-point as a dot in a square of +-theta_max (right: roll, up: pitch)
    w = img.size[0]
    cx, cy, r = w - 44, 44, 36
    d.rectangle([cx - r, cy - r, cx + r, cy + r], outline=(255, 255, 255), fill=(0, 0, 0))
    d.line([cx - r, cy, cx + r, cy], fill=(90, 90, 90))
    d.line([cx, cy - r, cx, cy + r], fill=(90, 90, 90))
    x, y = cx + r * roll / limit, cy - r * pitch / limit
    d.ellipse([x - 4, y - 4, x + 4, y + 4], fill=(255, 210, 0))
    d.text((cx - r, cy + r + 2), "set-point", fill=(255, 255, 255))
    return np.asarray(img)


def replay(registry: Any, run_dir: Path, out: Path, scenario: str | None = None, trial: int = 1,
           seed: int | None = None, every: int = 2, max_frames: int | None = None,
           size: tuple[int, int] = (360, 480)) -> dict[str, Any]:
    """Write trial ``trial`` (1-based) of ``scenario`` to ``out`` (.gif or .mp4); a frame every
    ``every`` agent steps (at 22.92 Hz: 11.5 frames per second of flight, played in real time).
    Returns the trial's outcome and the frame count."""
    from ..learning.gym_envs import ChaseRenderer
    from .factories import simulator_factory
    from .rundata import load_run, record_trajectories

    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ConfigError(f"replay: --out {out.name} must end in .gif or .mp4")
    if trial < 1:
        raise ConfigError(f"replay: --trial {trial} must be >= 1")
    if every < 1:
        raise ConfigError(f"replay: --every {every} must be >= 1")
    writer_mp4 = None
    if suffix == ".mp4":
        try:
            import imageio.v2 as imageio
        except ImportError:
            raise MissingDependencyError("replay: .mp4 needs imageio with ffmpeg: pip install 'landing[render]' "
                                         "(or write a .gif)") from None
        writer_mp4 = imageio
    run = load_run(registry, run_dir, Path(run_dir).name)
    rec = record_trajectories(registry, run, trial, scenario, seed)
    j = trial - 1
    cfg = run.config
    case = cfg.case
    if cfg.component("sim")[0] != "mujoco":  # the replay draws the MuJoCo scene of the run's body
        cfg_sim = ("mujoco", registry.get("simulator", "mujoco").default_config())
    else:
        cfg_sim = None
    sim = simulator_factory(registry, cfg, case, cfg_sim)(1)
    import mujoco

    m, d = sim.mj_model, sim.mj_data
    qv = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "vehicle0_free")]
    qp = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"platform0_{a}")] for a in "xyz"]
    renderer = ChaseRenderer(sim, 0, size)
    times = np.asarray(rec["time_s"], float)
    if times.ndim == 1:
        times = np.broadcast_to(times[:, None], rec["trajectory"].shape[:2])
    live = np.flatnonzero(times[:, j] <= rec["end_time_s"][j] + 1e-9)
    rows = live[::every]
    if max_frames is not None:
        rows = rows[:max_frames]
    traj, quat, sp = rec["trajectory"][:, j], rec["quaternion_wxyz"][:, j], rec["setpoints"][:, j]
    frames = []
    try:
        for k in rows:
            d.qpos[qv:qv + 3] = traj[k, :3]
            d.qpos[qv + 3:qv + 7] = quat[k]
            for a in range(3):
                d.qpos[qp[a]] = traj[k, 3 + a]
            dist = float(np.linalg.norm(traj[k, :2] - traj[k, 3:5]))
            lines = [f"{Path(run_dir).name}  {rec['scenario']}  trial {trial}",
                     f"t = {times[k, j]:5.2f} s   height {traj[k, 2] - traj[k, 5]:4.2f} m   xy gap {dist:4.2f} m",
                     f"set-point roll {math.degrees(sp[k, 0]):+5.1f} deg  pitch {math.degrees(sp[k, 1]):+5.1f} deg",
                     f"v_z {sp[k, 2]:+4.2f} m/s   end: {rec['end'][j]}"]
            frames.append(_overlay(renderer.render(), lines, sp[k, 0], sp[k, 1], case.theta_max_rad))
    finally:
        renderer.close()
        sim.close()
    if not frames:
        raise ConfigError(f"replay: trial {trial} recorded no steps")
    fps = case.f_ag_hz / every
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp{suffix}")
    if writer_mp4 is not None:
        # H.264 in yuv420p: the frame's sides are even, so nothing is resized (imageio's default
        # block of 16 would stretch 360 to 368 rows)
        writer_mp4.mimsave(tmp, frames, fps=fps, codec="libx264", pixelformat="yuv420p", macro_block_size=2)
    else:
        from PIL import Image

        imgs = [Image.fromarray(f) for f in frames]
        imgs[0].save(tmp, format="GIF", save_all=True, append_images=imgs[1:], duration=round(1000 / fps), loop=0)
    os.replace(tmp, out)
    return {"out": str(out), "frames": len(frames), "fps": fps, "scenario": rec["scenario"], "trial": trial,
            "seed": rec["seed"], "end": rec["end"][j], "success": bool(rec["success"][j]),
            "end_time_s": float(rec["end_time_s"][j])}
