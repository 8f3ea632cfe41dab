"""Videos of a trained population: its mean policy, then sampled perturbations of it, in one mp4,
each acting through ``Policy.actor`` as in the trainer's rollouts.

Frames come from the env's ``rgb_array`` rendering through Gymnasium's ``RecordVideo`` (mp4
writing needs ``moviepy``: ``pip install 'evoes[render]'``). MuJoCo renders offscreen through
EGL unless ``MUJOCO_GL`` says otherwise (``osmesa`` for a pure-software fallback).
"""

import os
import shutil
import tempfile

import gymnasium as gym
import numpy as np

from evoes.util import validation


#: The video formats ``record`` writes, by the suffix of its path.
FORMATS = (".mp4", ".gif")
#: A GIF holds every frame uncompressed by motion: at most this wide and this many frames a second.
GIF_WIDTH, GIF_FPS = 320, 10


class Captioned(gym.Wrapper):
    """Frames with ``caption`` (which policy this episode is: the mean or a sample) drawn on them."""

    caption = ""

    def render(self):
        frame = self.env.render()
        if frame is None or not self.caption:
            return frame
        from PIL import Image, ImageDraw

        image = Image.fromarray(np.asarray(frame))
        draw = ImageDraw.Draw(image)
        box = draw.textbbox((4, 4), self.caption)
        draw.rectangle((box[0] - 2, box[1] - 2, box[2] + 2, box[3] + 2), fill=(0, 0, 0))
        draw.text((4, 4), self.caption, fill=(255, 255, 255))
        return np.asarray(image)


def record(
    trainer,
    path: str | os.PathLike,
    samples: int = 4,
    *,
    horizon: int | None = None,
    seed: int = 0,
    fps: int | None = None,
    env_kwargs: dict | None = None,
) -> list[dict]:
    """Write one video of the mean policy (each component's centre for a mixture) followed by
    ``samples`` perturbations θ + σε drawn with ``seed``; returns one dict per episode (label,
    return, length, first and last frame).

    Args:
        trainer: the ``Trainer`` whose population is shown; its env must have a Gymnasium id.
        path: the video file, ``.mp4`` or ``.gif``.
        samples: how many perturbations follow the mean(s).
        horizon: the most steps of each episode (default: the run's, else the env's time limit).
        seed: the seed the perturbations are drawn with; episode i is reset with ``seed + i``.
        fps: frames a second (default: the env's ``render_fps``; a GIF at most 10).
        env_kwargs: keywords for ``gymnasium.make`` beside the run's ``env_kwargs``.

    Returns:
        One dict per episode, in the order they are shown.

    Raises:
        ValueError: ``path`` is not an ``.mp4`` or ``.gif`` or cannot be written, the run has no
            env id, the env does not render ``rgb_array`` frames, or neither the run nor the env
            limits an episode's length.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    from evoes.envs import make_env

    validation.writable_file("path", path)
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix not in FORMATS:
        raise ValueError(
            f"cannot write a video as {suffix or 'a file without a suffix'!r}: name a {' or '.join(FORMATS)} file"
        )
    if trainer.env_id is None:
        raise ValueError("rendering needs an env id (the trainer was built from an env instance or a factory)")
    samples = validation.non_negative_int("samples", samples)
    population, policy = trainer.population, trainer.policy
    centers, mixture = population.centers(), population.components > 1
    rng = np.random.default_rng(seed)
    episodes = [(f"component {k} centre" if mixture else "mean", centers[k]) for k in range(len(centers))]
    for i in range(samples):
        k = int(rng.integers(len(centers)))
        noise = rng.standard_normal(centers.shape[1]).astype(np.float32)
        episodes.append(
            (
                f"sample {i + 1}" + (f" (component {k})" if mixture else ""),
                centers[k] + np.float32(population.sigma) * noise,
            )
        )

    kwargs = {**trainer.env_kwargs, **(env_kwargs or {})}
    cannot = f"{trainer.env_id} does not render rgb_array frames, so it cannot be recorded"
    try:
        env = make_env(trainer.env_id, render_mode="rgb_array", **kwargs)
    except TypeError as error:
        raise ValueError(f"{cannot} ({error})") from None
    if env.render_mode != "rgb_array" or "rgb_array" not in env.metadata.get("render_modes", ()):
        env.close()
        raise ValueError(cannot)
    horizon = horizon if horizon is not None else trainer.horizon
    if horizon is None and getattr(env.spec, "max_episode_steps", None) is None:
        env.close()
        raise ValueError(f"{trainer.env_id} has no time limit and the run no horizon: pass one (--horizon)")
    normalization = trainer.obs_stats.normalization()
    summary, frame = [], 0
    scratch = tempfile.mkdtemp(prefix="evoes-video-")
    recorder = None
    try:
        # One recording spanning every episode: started at the first reset, written at close.
        captioned = Captioned(env)
        recorder = gym.wrappers.RecordVideo(
            captioned,
            os.path.join(scratch, "episodes"),
            episode_trigger=lambda episode: episode == 0,
            video_length=2**62,
            name_prefix="evoes",
            fps=fps,
            disable_logger=True,
        )
        for index, (label, params) in enumerate(episodes):
            act = policy.actor(params[None, :], normalization)
            captioned.caption = f"{label} ({index + 1}/{len(episodes)})"
            observation, _ = recorder.reset(seed=seed + index)
            total, length, first = 0.0, 0, frame
            frame += 1
            done = False
            while not done and (horizon is None or length < horizon):
                inputs = np.asarray(observation, dtype=np.float32).reshape(1, -1)
                observation, reward, terminated, truncated, _ = recorder.step(act(inputs)[0])
                total += float(reward)
                length += 1
                frame += 1
                done = terminated or truncated
            summary.append({"label": label, "return": total, "length": length, "frames": (first, frame - 1)})
        recorder.close()
        produced = os.path.join(scratch, "episodes", "evoes-episode-0.mp4")
        if not os.path.exists(produced):
            raise RuntimeError(f"RecordVideo wrote no video for {trainer.env_id}")
        path = os.fspath(path)
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        if suffix == ".gif":
            from moviepy import VideoFileClip

            with VideoFileClip(produced) as clip:
                small = clip.resized(width=min(clip.w, GIF_WIDTH)) if clip.w > GIF_WIDTH else clip
                small.write_gif(os.path.join(scratch, "video.gif"), fps=min(clip.fps, GIF_FPS), logger=None)
            produced = os.path.join(scratch, "video.gif")
        shutil.move(produced, path)
    finally:
        if recorder is None:
            env.close()
        elif recorder.recording:  # an episode failed: drop its frames instead of writing them at exit
            recorder.recorded_frames = []
            recorder.recording = False
            recorder.close()
        shutil.rmtree(scratch, ignore_errors=True)
    return summary
