"""``evoes render``: an offscreen mp4 of the mean policy and sampled perturbations, end to end."""

import imageio_ffmpeg
import numpy as np

from evoes import MaxVar, Trainer
from evoes.cli import main


def test_render_records_the_mean_and_the_samples_into_one_mp4(tmp_path, capsys):
    trainer = Trainer(MaxVar(population_size=4, sigma=0.05), "evoes/HalfCheetah-v5", horizon=3, workers=0)
    trainer.fit(1, progress=False, checkpoint_path=tmp_path / "ck.pt")
    video = tmp_path / "video.mp4"
    assert main(["render", str(tmp_path / "ck.pt"), "--samples", "2", "--size", "64", "48", "--out", str(video)]) == 0
    out = capsys.readouterr().out
    assert "mean" in out and "sample 1" in out and "sample 2" in out and "sample 3" not in out
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(video))
    expected = 3 * (1 + 3)  # three episodes of a reset frame and three steps
    # moviepy computes the frame count as int(duration * fps) and can lose the last frame to rounding.
    assert frames in (expected - 1, expected)
    reader = imageio_ffmpeg.read_frames(str(video))
    meta = next(reader)
    assert meta["size"] == (64, 48)
    first = np.frombuffer(next(reader), dtype=np.uint8)
    assert first.size == 64 * 48 * 3 and first.std() > 0  # a rendered scene, not a blank frame
    reader.close()


def test_render_refuses_an_env_without_frames(tmp_path, capsys):
    trainer = Trainer(MaxVar(population_size=4, sigma=0.5), "evoes/InterferencePattern-v0", workers=0)
    trainer.save(tmp_path / "ck.pt")
    assert main(["render", str(tmp_path / "ck.pt"), "--out", str(tmp_path / "v.mp4")]) == 2
    assert "evoes/InterferencePattern-v0 does not render rgb_array frames" in capsys.readouterr().err
    assert not (tmp_path / "v.mp4").exists()


def test_render_writes_a_gif_for_a_gif_and_refuses_a_suffix_it_cannot_write(tmp_path, capsys):
    trainer = Trainer(MaxVar(population_size=4, sigma=0.05), "evoes/HalfCheetah-v5", horizon=2, workers=0)
    trainer.save(tmp_path / "ck.pt")
    gif = tmp_path / "video.gif"
    assert main(["render", str(tmp_path / "ck.pt"), "--samples", "1", "--size", "32", "24", "--out", str(gif)]) == 0
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")
    capsys.readouterr()
    for name in ("video.avi", "video"):
        assert main(["render", str(tmp_path / "ck.pt"), "--out", str(tmp_path / name)]) == 2
        assert "name a .mp4 or .gif file" in capsys.readouterr().err
        assert not (tmp_path / name).exists()


def test_each_frame_says_which_policy_it_shows():
    import numpy as np

    from evoes.outputs.video import Captioned

    class Frames:
        """The least env Captioned wraps: one black frame."""

        def render(self):
            return np.zeros((40, 200, 3), np.uint8)

    captioned = Captioned.__new__(Captioned)
    captioned.env = Frames()
    plain = captioned.render()
    assert not plain.any()
    captioned.caption = "mean (1/3)"
    mean = captioned.render()
    assert mean.shape == plain.shape and mean[:20, :80].any() and not mean[25:].any()
    captioned.caption = "sample 1 (2/3)"
    assert not np.array_equal(captioned.render(), mean)
