"""A floating Dex-3 at the retargeted palm target holds the rendered object; off target it does not."""

from _perception_scene import pipeline_for, rendered
from hero.sim.hand_probe import probe_grasp


def test_the_retargeted_grasp_lifts_the_can_and_a_misplaced_one_does_not():
    setup, plant, frame = rendered("standard")
    res = pipeline_for("standard").run(frame, setup.query)
    T_wb = plant.privileged.pelvis_pose()
    T_palm, T_pre = T_wb @ res.dex3.T_base_palm, T_wb @ res.dex3.T_base_pregrasp
    target = setup.placement(setup.target)
    ok = probe_grasp(res.dex3.hand, target, setup.table.height, T_palm, T_pre, res.dex3.closure)
    assert ok.lifted and ok.rise > 0.08 and ok.pushed_on_approach < 0.01  # lifted 10 cm, held 2 s
    away = T_palm.copy()
    away[:3, 3] -= 0.12 * (T_wb[:3, :3] @ res.selection.grasp.approach)  # 12 cm short of the object
    missed = probe_grasp(res.dex3.hand, target, setup.table.height, away, T_pre, res.dex3.closure)
    assert not missed.lifted and abs(missed.rise) < 0.01
