"""``jflex animate``: the GIF has a frame per 1/fps of simulated time, and the drawn pole is the
rollout's (joint positions from the relative angles, checked in closed form)."""

import numpy as np
import pytest
from PIL import Image

from jflex.cli import main
from jflex.cli.animate import pole_points


def test_pole_points_sum_the_relative_angles():
    pts = pole_points(0.5, np.array([np.pi / 2, -np.pi / 2]), np.array([1.0, 2.0]))
    # link 1 lies along +x from the pivot, link 2 back upright: (0.5, 0) → (1.5, 0) → (1.5, 2)
    np.testing.assert_allclose(pts, [[0.5, 0.0], [1.5, 0.0], [1.5, 2.0]], atol=1e-12)


def test_animate_writes_a_gif_with_one_frame_per_step_of_fps(tmp_path, capsys):
    out = tmp_path / "move.gif"
    assert main(["animate", "--set", "simulation.t_final=0.6", "--fps", "10", "--out", str(out)]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 7                     # t = 0, 0.1, …, 0.6 s
    assert f"wrote {out}" in capsys.readouterr().out


def test_animate_refuses_bad_flags(tmp_path, cli_error, capsys):
    assert "--out" in cli_error(["animate", "--out", str(tmp_path / "move.mp4")])
    assert "--exaggerate" in cli_error(["animate", "--exaggerate", "-1"])
    with pytest.raises(SystemExit) as e:            # argparse's refusal: one line, exit 2
        main(["animate", "--fps", "0"])
    assert e.value.code == 2 and "--fps" in capsys.readouterr().err
