"""`hero view` and the `--view` options: a recorded reach replays, a reach runs with the viewer open, and bad
viewer options are refused with one clear line before anything runs."""

from __future__ import annotations

import numpy as np
import pytest

from hero.cli.main import EXIT_BAD_INPUT, build_parser, main
from hero.cli.view_cmd import chain


@pytest.fixture(scope="module")
def reach_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("reach")
    assert (
        main(
            [
                "reach",
                "--seconds",
                "1",
                "--view",
                "--view-port",
                "0",
                "--view-hold",
                "0",
                "--view-speed",
                "0",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    return out


def test_reach_with_the_viewer_records_what_the_robot_believed(reach_dir, capfd):
    with np.load(reach_dir / "log.npz") as log:
        n = log["time"].size
        assert n == 50
        assert log["pelvis_estimated"].shape == (n, 4, 4) and log["q_measured"].shape == (n, 29)
        assert log["q_hands"].shape == (n, 14)


def test_view_replays_a_recorded_reach(reach_dir, capfd):
    assert main(["view", str(reach_dir), "--speed", "0", "--hold", "0", "--port", "0", "--truth"]) == 0
    cap = capfd.readouterr()
    assert "replayed 50 states" in cap.out
    assert "http://127.0.0.1:" in cap.err
    assert "viser" not in cap.out  # viser's own banner is kept off the command's output


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["view", "/nonexistent/run", "--hold", "0"], "no recorded run at /nonexistent/run"),
        (["view", "RUN", "--speed", "-1", "--hold", "0"], "speed must lie in [0, 100]"),
        (["view", "RUN", "--hold", "-3"], "hold must lie in [0, 86400] s"),
        (["view", "RUN", "--port", "70000"], "port must lie in [0, 65535]"),
        (["view", "RUN", "--host", "192.0.2.1", "--hold", "0"], "cannot listen on '192.0.2.1'"),
        (["reach", "--view", "--view-speed", "500"], "speed must lie in [0, 100]"),
        (["reach", "--view", "--view-host", "192.0.2.1"], "cannot listen on '192.0.2.1'"),
        (["grasp", "--view", "--view-port", "-2"], "port must lie in [0, 65535]"),
    ],
)
def test_bad_viewer_options_are_refused_clearly(argv, needle, reach_dir, tmp_path, capsys):
    argv = [str(reach_dir) if a == "RUN" else a for a in argv]
    if argv[0] in ("reach", "grasp"):
        argv += ["--out", str(tmp_path / "x")]
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main(argv))
    assert exc.value.code == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err
    assert not (tmp_path / "x" / "summary.json").exists()


def test_view_options_default_to_loopback():
    for cmd in (["reach"], ["grasp"]):
        args = build_parser().parse_args(cmd)
        assert args.view is False and args.view_host == "127.0.0.1" and args.view_port == 8080
    args = build_parser().parse_args(["view", "runs/reach"])
    assert args.host == "127.0.0.1" and args.speed == 1.0 and args.hold is None


def test_chain_calls_each_callback_in_order():
    calls = []
    assert chain(None, None) is None
    both = chain(lambda x: calls.append(("a", x)), None, lambda x: calls.append(("b", x)))
    both(1)
    assert calls == [("a", 1), ("b", 1)]
