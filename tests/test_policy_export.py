"""ONNX export of π_t: the graph computes what the PyTorch network computes, and the contract travels with it."""

from __future__ import annotations

import json

import numpy as np
import onnx
import pytest
import torch

from hero.cli.main import main
from hero.control import policy_contract as pc
from hero.train.export import export_onnx, load_checkpoint, onnx_actions, save_checkpoint
from hero.train.policy_network import DualActor, NetworkConfig


def _model(skip: str, hidden=(32, 16)) -> DualActor:
    torch.manual_seed(3)
    m = DualActor(NetworkConfig(hidden=hidden, action_skip=skip))
    rng = np.random.default_rng(0)
    m.set_normalization(
        rng.normal(size=pc.OBS_DIM), rng.uniform(0.2, 2, pc.OBS_DIM), rng.normal(size=29), rng.uniform(0.01, 1, 29)
    )
    return m.eval()


@pytest.mark.parametrize("skip", ["none", "arms"])
def test_onnx_matches_pytorch(tmp_path, skip):
    model = _model(skip)
    path = export_onnx(model, tmp_path, {"note": "test"})
    x = np.random.default_rng(1).normal(size=(8, pc.OBS_DIM)).astype(np.float32) * 3
    with torch.no_grad():
        ref = model(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(onnx_actions(path, x), ref, atol=1e-5, rtol=0)


def test_skip_adds_the_previous_action_to_the_arms():
    model = _model("arms")
    x = torch.zeros(1, pc.OBS_DIM)
    x2 = x.clone()
    x2[0, pc.LAST_ACTION_COLUMNS] = torch.arange(29, dtype=torch.float32)
    with torch.no_grad():
        # the heads see x2 too, so compare with the heads' own contribution removed
        d = model(x2) - model.heads(x2) * model.action_std - (model(x) - model.heads(x) * model.action_std)
    expected = np.where(np.arange(29) >= 15, np.arange(29), 0)
    np.testing.assert_allclose(d.numpy()[0], expected, atol=1e-5)


def test_metadata_round_trips(tmp_path):
    model = _model("arms")
    path = export_onnx(model, tmp_path, {"dataset_steps": 123})
    props = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    meta = pc.decode_metadata(props)
    for k, v in pc.contract_metadata().items():
        assert meta[k] == v
    assert meta["network"]["action_skip"] == "arms" and meta["training"] == {"dataset_steps": 123}
    assert json.loads((tmp_path / "policy.json").read_text()) == meta
    g = onnx.load(str(path)).graph
    assert [i.name for i in g.input] == ["obs"] and [o.name for o in g.output] == ["actions"]


def test_checkpoint_round_trip_and_export_cli(tmp_path, capsys):
    model = _model("arms")
    ck = save_checkpoint(tmp_path / "student.pt", model, {"iteration": 4})
    back, training = load_checkpoint(ck)
    x = torch.randn(4, pc.OBS_DIM)
    with torch.no_grad():
        np.testing.assert_allclose(back(x).numpy(), model(x).numpy(), atol=1e-6)
    assert training == {"iteration": 4}
    assert main(["export", "policy", "--checkpoint", str(ck), "--out", str(tmp_path / "exp")]) == 0
    meta = json.loads((tmp_path / "exp" / "policy.json").read_text())
    assert meta["training"]["iteration"] == 4 and meta["contract"] == pc.CONTRACT
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    assert main(["export", "policy", "--checkpoint", str(tmp_path / "junk.pt"), "--out", str(tmp_path / "x")]) == 2
    assert main(["export", "policy", "--checkpoint", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "not a policy checkpoint" in err and "not found" in err and "Traceback" not in err
