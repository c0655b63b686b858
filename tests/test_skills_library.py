import numpy as np
import pytest

from adadex.skills import Scene, SkillError, SkillLibrary, load_skill_policy, orientation_from_pose
from adadex.skills.library import quat_wxyz_to_matrix


def test_default_manifest_has_the_three_bleach_skills():
    lib = SkillLibrary.load()
    assert lib.names == ["bleach_bottom", "bleach_upper_middle", "bleach_lying"]
    s = lib.get("bleach_lying")
    assert s.task == "bleach_lying" and s.reference == "bleach_lying"
    assert s.preconditions.object == "bleach" and s.preconditions.orientation == "lying"
    assert [x.preconditions.orientation for x in lib.skills] == ["standing", "standing", "lying"]
    assert all(x.description for x in lib.skills)
    assert lib.index("bleach_upper_middle") == 1


def test_manifest_tasks_exist_in_envs():
    envs = pytest.importorskip("adadex.envs")
    tasks = getattr(envs, "TASKS", None)
    if tasks is None:
        pytest.skip("adadex.envs.TASKS not there yet")
    for s in SkillLibrary.load().skills:
        assert s.task in tasks


def test_unknown_skill_and_missing_manifest(tmp_path):
    with pytest.raises(SkillError, match="unknown skill 'nope'"):
        SkillLibrary.load().get("nope")
    with pytest.raises(SkillError, match="not found"):
        SkillLibrary.load(tmp_path / "none.yaml")


@pytest.mark.parametrize(
    "text, match",
    [
        ("skills: [", "not valid YAML"),
        ("skills: []", "non-empty 'skills'"),
        ("skills:\n  - name: a\n    task: t\n", "lacks reference, description, preconditions"),
        ("skills:\n  - {name: a, task: t, reference: r, description: d, preconditions: {object: bleach, orientation: upside}}",
         "orientation 'upside'"),
        ("skills:\n  - {name: a, task: t, reference: r, description: d, preconditions: {object: b, orientation: lying}}\n"
         "  - {name: a, task: t, reference: r, description: d, preconditions: {object: b, orientation: lying}}",
         "duplicate"),
        ("skills:\n  - {name: a, task: t, reference: r, description: d, grasp_height: 7, "
         "preconditions: {object: b, orientation: standing}}", r"grasp_height 7 outside \[0, 1\]"),
        ("skills:\n  - {name: a, task: t, reference: r, description: d, grasp_height: high, "
         "preconditions: {object: b, orientation: standing}}", "grasp_height 'high' is not a number"),
        ("skills:\n  - {name: a, task: t, reference: r, description: d, success_rate: 1.7, "
         "preconditions: {object: b, orientation: standing}}", r"success_rate 1.7 outside \[0, 1\]"),
    ],
)
def test_bad_manifests_one_line(tmp_path, text, match):
    p = tmp_path / "m.yaml"
    p.write_text(text)
    with pytest.raises(SkillError, match=match) as e:
        SkillLibrary.load(p)
    assert "\n" not in str(e.value)


def test_missing_checkpoint_is_one_line(tmp_path):
    s = SkillLibrary.load().get("bleach_bottom")
    with pytest.raises(SkillError, match="checkpoint not found") as e:
        load_skill_policy(s, root=tmp_path)
    assert "\n" not in str(e.value)


def test_recorded_success_from_metrics(tmp_path):
    s = SkillLibrary.load().get("bleach_bottom")
    d = tmp_path / s.checkpoint
    d.mkdir(parents=True)
    (d / "metrics.json").write_text('{"test_success_rate": 0.8}')
    assert s.recorded_success(tmp_path) == pytest.approx(0.8)
    assert SkillLibrary.load().get("bleach_lying").recorded_success(tmp_path) is None


def _quat_axis(axis, ang):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([[np.cos(ang / 2)], np.sin(ang / 2) * axis])


def test_orientation_from_pose():
    assert orientation_from_pose([0, 0, 0.1, 1, 0, 0, 0]) == "standing"
    assert orientation_from_pose(np.r_[0, 0, 0.1, _quat_axis([0, 0, 1], 1.0)]) == "standing"  # yaw only
    assert orientation_from_pose(np.r_[0, 0, 0.1, _quat_axis([0, 1, 0], np.pi / 2)]) == "lying"
    assert orientation_from_pose(np.r_[0, 0, 0.1, _quat_axis([1, 0, 0], np.pi)]) == "standing"  # upside down
    m = np.eye(4)
    m[:3, :3] = quat_wxyz_to_matrix(_quat_axis([1, 0, 0], np.pi / 2))
    assert orientation_from_pose(m) == "lying"
    assert Scene.coerce({"obj_pose": [0, 0, 0, 1, 0, 0, 0]}).orientation == "standing"
    with pytest.raises(SkillError):
        Scene.coerce("sideways")
