"""People (issue 5): MakeHuman bodies, captured motion retargeted onto them, locomotion
through free space, and their ground truth in a real render."""

from dataclasses import replace

import sys

import numpy as np
import pytest
from helpers import TINY, plan_cast, surface_flow
from scipy.spatial.transform import Rotation

from dr_render.assembly import assemble, frame_times, locomotion
from dr_render.assembly.people import clothing, gait, gestures, human_body, motion_capture, retarget
from dr_render.assembly.actors import posed_vertices
from dr_render.cameras import project
from dr_render.motion_metrics import measure_gait, walking_frames
from dr_render.spec import load_spec


@pytest.fixture(scope="module")
def body():
    rng = np.random.default_rng(4)
    params = human_body.sample_shape_params(rng)
    return clothing.dress(human_body.build_shape(params), clothing.sample_outfit(rng, params))


def test_shape_sampling_is_deterministic_and_varied():
    shapes = [human_body.build_shape(human_body.sample_shape_params(np.random.default_rng(s))) for s in (1, 1, 2, 3)]
    assert np.array_equal(shapes[0].vertices, shapes[1].vertices)
    assert not np.allclose(shapes[0].vertices, shapes[2].vertices)
    for shape in shapes:
        body = shape.vertices[human_body.load_base_mesh().vertex_groups["body"]]
        assert body[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # soles on the floor
        assert body[:, 2].max() == pytest.approx(shape.params["stature_m"], rel=1e-9)
        assert np.allclose(shape.weights.sum(axis=1), 1.0)
        lo, hi = body.min(axis=0), body.max(axis=0)  # the refitted skeleton lies inside its body
        assert np.all((shape.skeleton.heads >= lo - 0.02) & (shape.skeleton.heads <= hi + 0.02))
    statures = [human_body.sample_shape_params(np.random.default_rng(s))["stature_m"] for s in range(200)]
    assert 1.45 <= min(statures) and max(statures) <= 2.0 and np.std(statures) > 0.06


def test_skeleton_follows_the_shape():
    """Refitted joints sit inside the limbs of the shaped mesh: each knee and elbow is near the
    centre of its limb's cross-section at that height, for a short and a tall body."""
    for height in (0.1, 0.9):
        shape = human_body.build_shape({"height": height, "gender": 1.0, "age": 0.5, "weight": 0.8})
        body = shape.vertices[human_body.load_base_mesh().vertex_groups["body"]]
        for joint in ("LeftLeg", "RightLeg", "LeftForeArm"):
            centre = shape.skeleton.heads[shape.skeleton.index(joint)]
            near = body[(np.abs(body[:, 2] - centre[2]) < 0.01) & (np.linalg.norm(body[:, :2] - centre[:2], axis=1) < 0.15)]
            assert len(near) > 10
            assert np.linalg.norm(near[:, :2].mean(axis=0) - centre[:2]) < 0.03, (height, joint)
    short = human_body.build_shape({"height": 0.1, "gender": 1.0, "age": 0.5})
    tall = human_body.build_shape({"height": 0.9, "gender": 1.0, "age": 0.5})
    knee = short.skeleton.index("LeftLeg")
    assert tall.skeleton.heads[knee, 2] > short.skeleton.heads[knee, 2] * 1.15


def _bone_lengths(skeleton, heads):
    child = np.flatnonzero(skeleton.parents >= 0)
    return np.linalg.norm(heads[..., child, :] - heads[..., skeleton.parents[child], :], axis=-1)


@pytest.mark.parametrize("clip", [("deepmimic", "walk"), ("deepmimic", "kick"), ("cmu", "01_01")])
def test_retargeted_motion_keeps_bone_lengths(body, clip):
    motion = retarget.retarget(locomotion.load_clip(*clip), body.skeleton, 30.0)
    heads = retarget.joint_heads(body.skeleton, motion.rotations, motion.root)
    rest = _bone_lengths(body.skeleton, body.skeleton.heads)
    assert np.allclose(_bone_lengths(body.skeleton, heads), rest, atol=1e-9)
    assert np.allclose(np.linalg.det(motion.rotations), 1.0)


def test_rest_pose_alignment_turns_target_bones_onto_the_source_rest_pose(body):
    """A CMU clip held in its own rest pose (splayed legs) puts the target's thighs along the
    CMU thighs, not along the target's own rest thighs: the alignment the assets note asks for."""
    clip = motion_capture.cmu_clip("01_01")
    still = motion_capture.Clip(clip.name, clip.source, clip.licence, clip.joints, clip.parents, clip.offsets,
                                clip.ends, Rotation.identity(len(clip.joints)), np.zeros((1, 3)), clip.fps, clip.up,
                                clip.hips)
    motion = retarget.retarget(still, body.skeleton, clip.fps)
    heads = retarget.joint_heads(body.skeleton, motion.rotations, motion.root)[0]
    axes = retarget.source_axes(clip)
    rest = clip.rest_positions()
    for thigh, knee in (("LeftUpLeg", "LeftLeg"), ("RightUpLeg", "RightLeg")):
        source = axes @ (rest[clip.joints.index(knee)] - rest[clip.joints.index(thigh)])
        target = heads[body.skeleton.index(knee)] - heads[body.skeleton.index(thigh)]
        cos = source @ target / np.linalg.norm(source) / np.linalg.norm(target)
        assert cos > 0.9999
    own = body.skeleton.tails[body.skeleton.index("LeftUpLeg")] - body.skeleton.heads[body.skeleton.index("LeftUpLeg")]
    splay = np.degrees(np.arccos(abs(own @ target) / np.linalg.norm(own) / np.linalg.norm(target)))
    assert splay > 5.0  # the CMU rest pose really differs from the body's


def test_bvh_reader_against_hand_computed_pose(tmp_path):
    """A two-bone BVH: the knee bent 90 degrees about X puts the foot where trigonometry says."""
    text = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT LeftUpLeg
  {
    OFFSET 1 0 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    JOINT LeftLeg
    {
      OFFSET 0 -4 0
      CHANNELS 3 Zrotation Yrotation Xrotation
      End Site
      {
        OFFSET 0 -4 0
      }
    }
  }
  JOINT RightUpLeg
  {
    OFFSET -1 0 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 -8 0
    }
  }
}
MOTION
Frames: 1
Frame Time: 0.5
0 8 0 0 0 0 0 0 0 0 0 90 0 0 0
"""
    path = tmp_path / "legs.bvh"
    path.write_text(text)
    clip = motion_capture.read_bvh(path, "test")
    assert clip.fps == 2.0 and clip.hips == ("LeftUpLeg", "RightUpLeg")
    world = clip.world_rotations().as_matrix().reshape(1, -1, 3, 3)[0]
    knee = clip.rest_positions()[2] + np.array([0.0, 8.0, 0.0])
    foot = knee + world[2] @ clip.ends["LeftLeg"]
    assert np.allclose(foot, [1.0, 4.0, -4.0])  # +90 about X turns (0, -4, 0) into (0, 0, -4)
    assert np.allclose(retarget.source_axes(clip), [[0, 0, 1], [1, 0, 0], [0, 1, 0]])  # faces +z, left +x


@pytest.fixture(scope="module")
def long_scenes():
    people_only = replace(load_spec("apartment_0"), animal_share=0.0)
    return [assemble(people_only, seed, 300, 30.0, n_actors=2) for seed in (7, 11)]


def test_people_stand_on_the_floor_with_planted_feet(long_scenes):
    times = frame_times(300, 30.0)
    steps = []
    for scene in long_scenes:
        for actor, record in zip(scene.actors, scene.params["actors"]):
            lowest = actor.vertex_frames[:, :, 2].min(axis=1)
            assert lowest.min() > -0.005  # never sinks into the floor
            assert (lowest < 0.001).mean() > 0.75  # touches it unless jumping or kicking
            walking = walking_frames(times, record["acts"])
            steps.append(measure_gait(actor.rest.vertices, actor.vertex_frames, walking, 30.0).slide_m)
    steps = np.concatenate(steps)
    assert len(steps) >= 10
    assert np.median(steps) < 0.05, f"feet slide {np.median(steps):.3f} m per step"


def test_walking_people_stay_in_free_space_and_apart(long_scenes):
    times = frame_times(300, 30.0)
    for scene in long_scenes:
        for actor, record in zip(scene.actors, scene.params["actors"]):
            # Visits to furniture go up to it or onto it by design (tests/test_visits.py).
            visits = [a for a in record["acts"] if a["clip"].startswith(("sit on ", "reach onto "))]
            away = walking_frames(times, visits, 0.0)
            centre = actor.vertex_frames[away][:, :, :2].mean(axis=1)
            assert scene.occupancy.clearance_at(centre).min() >= 0.25
            assert scene.occupancy.clearance_at(actor.root_path[:, :2]).min() >= 0.25
        a, b = scene.actors
        assert np.linalg.norm(a.root_path - b.root_path, axis=1).min() >= 0.7


def test_cast_varies_with_the_seed_and_records_its_assets(long_scenes):
    records = [r for scene in long_scenes for r in scene.params["actors"]]
    assert len({round(r["shape"]["stature_m"], 3) for r in records}) == len(records)
    assert any(r["acts"] for r in records)
    names = " ".join(a.name + " " + a.licence for a in long_scenes[0].assets)
    assert "MakeHuman" in names and "CC0-1.0" in names and "humanoid3d_walk" in names
    # Recorded relative to their package: another node's environment lives elsewhere (#46).
    recorded = [a.source for a in long_scenes[0].assets] + [m for r in records for m in r["motion"]]
    assert not [s for s in recorded if s.startswith(sys.prefix)], sys.prefix
    assert "site-packages/pybullet_data/data/motions/humanoid3d_walk.txt" in recorded
    again = assemble(replace(load_spec("apartment_0"), animal_share=0.0), 7, 300, 30.0, n_actors=2)
    assert np.array_equal(again.actors[0].vertex_frames, long_scenes[0].actors[0].vertex_frames)


@pytest.mark.render
def test_deforming_arm_flow_matches_projected_skinned_vertices(tmp_path):
    """Flow on a person's arm, rendered by Cycles, against the skinned arm surface projected
    at t and t+1 (an independent oracle), with the arm's motion relative to the body mattering."""
    from dr_render.pipeline import render_sequence
    from dr_render.io.sequence import Sequence

    settings = replace(TINY, width=160, height=120, samples=4)
    plan = plan_cast("room_0", 5, settings, 1, animal_share=0.0)
    render_sequence(plan, settings, tmp_path, progress=False)
    seq = Sequence(tmp_path)
    actor = plan.scene.actors[0]
    arm_faces = np.flatnonzero(_arm_vertex_mask(actor)[actor.rest.faces].all(axis=1))
    checked = 0
    for view in ("left", "right"):
        frame = 1
        found = surface_flow(seq, actor, arm_faces, view, frame)
        if found is None:
            continue
        flow, oracle, points, uv = found
        err = np.linalg.norm(flow - oracle, axis=1)
        assert err.mean() < 0.01, f"{view}: arm flow off by {err.mean():.4f} px"
        shift = actor.root_path[frame + 2] - actor.root_path[frame + 1]  # the body's own travel alone
        rigid, _ = project(points + shift, seq.K, seq.world2cam(view, frame + 1))
        assert np.linalg.norm(uv - rigid, axis=1).mean() > 0.05  # the arm swings: deformation shows in flow
        checked += 1
    assert checked >= 1
    people = [row for row in seq.metadata["instances"] if row["category"] == "person"]
    assert [(row["id"], row["foreground"]) for row in people] == [(actor.instance_id, True)]


def _arm_vertex_mask(actor) -> np.ndarray:
    """Vertices that sit beside the torso at arm height in the first frame's pose: found from
    the posed mesh alone, as the outermost fifth of the body's width."""
    rest = actor.rest.vertices
    width = np.abs(rest[:, 1])
    return (width > np.percentile(width, 80)) & (rest[:, 2] > 0.8) & (rest[:, 2] < 1.45)


def _walk(body, style, speed_ratio=1.0, seconds=12.0):
    """The gait measured on ``body`` walking a 3 m circle for ``seconds`` in ``style`` (no acts)."""
    times = frame_times(int(seconds * 30.0), 30.0)
    angle = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    show = locomotion.walk_only(body.skeleton, style, speed_ratio, times, 30.0,
                                3.0 * np.column_stack([np.cos(angle), np.sin(angle)]))
    verts = posed_vertices(body, show.rotations, show.root, 30.0)
    return measure_gait(body.mesh.vertices, verts, np.ones(len(times), bool), 30.0)


def test_gait_style_changes_the_measured_stride_cadence_and_arm_swing(body):
    """The style's edits show in the skinned vertices: a longer stride at the same speed is
    measured longer with a lower cadence, a wider arm swing as a wider fore-aft range of the
    hands; the feet stay planted."""
    plain = gait.GaitStyle(1.0, 1.0, 1.0, 0.0, 0.0, 0.0, "swing", 0.0)
    long_stride = _walk(body, replace(plain, stride_scale=1.12))
    short_stride = _walk(body, replace(plain, stride_scale=0.88))
    assert np.median(long_stride.stride_m) > 1.15 * np.median(short_stride.stride_m)
    assert np.median(long_stride.cadence_spm) < 0.9 * np.median(short_stride.cadence_spm)
    wide, narrow = _walk(body, replace(plain, arm_swing=1.5)), _walk(body, replace(plain, arm_swing=0.5))
    assert wide.arm_swing_m > 1.6 * narrow.arm_swing_m
    faster = _walk(body, plain, speed_ratio=1.25)
    assert np.median(faster.stride_m) > 1.05 * np.median(_walk(body, plain).stride_m)  # stride grows with speed
    for g in (long_stride, short_stride, wide, narrow, faster):
        assert np.median(g.slide_m) < 0.05


def test_people_of_one_sequence_never_share_a_gait(long_scenes):
    times = frame_times(300, 30.0)
    compared = 0
    for scene in long_scenes:
        records = scene.params["actors"]
        assert records[0]["gait"] != records[1]["gait"]
        gaits = [measure_gait(a.rest.vertices, a.vertex_frames, walking_frames(times, r["acts"]), 30.0)
                 for a, r in zip(scene.actors, records)]
        swing = abs(gaits[0].arm_swing_m - gaits[1].arm_swing_m)
        cadence = abs(np.median(gaits[0].cadence_spm) - np.median(gaits[1].cadence_spm))
        strides = [np.median(g.stride_m) for g in gaits]
        stride = abs(strides[0] - strides[1]) / max(strides)
        if np.isnan(swing) and any(a["clip"].startswith(("sit on ", "reach onto ")) for r in records for a in r["acts"]):
            continue  # one of them spends the sequence visiting furniture: too few steps to measure
        if not all(len(g.stride_m) for g in gaits):
            continue  # a short walk between acts, no whole stride of one foot to measure
        compared += 1
        assert swing > 0.03 or cadence > 4.0 or stride > 0.08, (swing, cadence, stride)
    assert compared
    styles = [gait.sample_gait_style(np.random.default_rng(s)) for s in range(200)]
    assert np.std([s.arm_swing for s in styles]) > 0.3 and np.std([s.stride_scale for s in styles]) > 0.05
    assert 0.05 < np.mean([s.hands == "pockets" for s in styles]) < 0.25


def test_a_mirrored_act_is_the_act_reflected_left_to_right(body):
    """Joint positions of the mirrored motion are those of the captured one reflected in the
    body's mid plane, the left hand where the right one was (the rest body is symmetric)."""
    skeleton = body.skeleton
    assert np.allclose(skeleton.heads * [1, -1, 1], skeleton.heads[[skeleton.index(retarget.mirror_name(n))
                                                                   for n in skeleton.names]], atol=5e-3)
    motion = retarget.retarget(locomotion.load_clip("deepmimic", "punch"), skeleton, 30.0)
    mirrored = motion.mirrored(skeleton)
    heads, heads_m = (retarget.joint_heads(skeleton, m.rotations, m.root) for m in (motion, mirrored))
    left, right = skeleton.index("LeftHand"), skeleton.index("RightHand")
    assert np.abs(heads_m[:, left] - heads[:, right] * [1, -1, 1]).max() < 0.01
    assert np.abs(heads[:, left] - heads[:, right] * [1, -1, 1]).max() > 0.1  # the punch is one-sided
    assert np.allclose(mirrored.mirrored(skeleton).rotations, motion.rotations)


def test_gestures_put_the_hands_and_head_where_they_say_and_keep_the_feet_still(body):
    """Made-here acts, from the joints of the posed skeleton: pointing holds the right hand
    forward at shoulder height, waving raises it above the head, the phone brings both hands
    in front of the chest and bows the head, looking around turns the head both ways, talking
    turns trunk and head to the left with the right hand beating in front; the soles stay
    where they stand throughout."""
    skeleton = body.skeleton
    cycle = locomotion.walk_cycle(skeleton, 30.0).motion
    j = {n: skeleton.index(n) for n in ("RightHand", "LeftHand", "RightArm", "Head", "Spine1", "Neck")}
    for name in gestures.GESTURES:
        motion = gestures.gesture(name, skeleton, cycle.rotations, float(cycle.root[:, 2].mean()), 30.0)
        heads = retarget.joint_heads(skeleton, motion.rotations, motion.root)
        mid = heads[len(heads) // 2]
        arm = np.linalg.norm(mid[j["RightHand"]] - mid[j["RightArm"]])
        if name == "point":
            assert mid[j["RightHand"], 0] - mid[j["RightArm"], 0] > 0.85 * arm
            assert abs(mid[j["RightHand"], 2] - mid[j["RightArm"], 2]) < 0.2 * arm
        elif name == "wave":
            assert heads[:, j["RightHand"], 2].max() > mid[j["Head"], 2] + 0.1
        elif name == "phone":
            for hand in ("RightHand", "LeftHand"):
                assert mid[j[hand], 0] - mid[j["Spine1"], 0] > 0.15
                assert mid[j["Spine1"], 2] - 0.25 < mid[j[hand], 2] < mid[j["Neck"], 2]
        look = np.degrees(locomotion.facing(motion.rotations[:, j["Head"]]))
        if name == "look_around":
            assert look.max() > 40 and look.min() < -40
        elif name == "talk":  # turned to the left, the right hand ahead of the body and beating
            assert look[len(look) // 2] > 55
            assert np.degrees(locomotion.facing(motion.rotations[len(look) // 2, j["Spine1"]])) > 25
            hand = heads[len(heads) // 4: -len(heads) // 4, j["RightHand"], 2]
            assert mid[j["RightHand"], 0] - mid[j["Spine1"], 0] > 0.1 and np.ptp(hand) > 0.03
        assert abs(look[0]) < 5 and abs(look[-1]) < 5  # eased in and out from the standing pose
        verts = posed_vertices(body, motion.rotations, motion.root, motion.fps)
        soles = body.sole_vertices
        assert np.abs(verts[:, soles, :2] - verts[:1, soles, :2]).max() < 1e-6, name
        assert verts[:, soles, 2].min() == pytest.approx(0.0, abs=1e-9)
    right = gestures.gesture("talk", skeleton, cycle.rotations, float(cycle.root[:, 2].mean()), 30.0,
                             towards_rad=np.radians(-60.0))  # to someone at the right: head there, trunk half-way
    mid = len(right.root) // 2
    assert np.degrees(locomotion.facing(right.rotations[mid, j["Head"]])) == pytest.approx(-60.0, abs=6.0)
    assert np.degrees(locomotion.facing(right.rotations[mid, j["Spine1"]])) == pytest.approx(-30.0, abs=6.0)


def test_a_walk_stops_for_a_gesture_and_walks_on(body):
    times = frame_times(300, 30.0)
    angle = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    loop = 3.0 * np.column_stack([np.cos(angle), np.sin(angle)])
    cycle = locomotion.walk_cycle(body.skeleton, 30.0)
    show = locomotion.perform(body.skeleton, cycle, loop, times, locomotion.captured_pace(cycle), 0.0,
                              np.random.default_rng(1), 30.0, acts=(("gesture", "wave"),))
    assert show.acts and all(clip.startswith("wave") for _, _, clip in show.acts)
    assert ("generated by dr-render (gesture): wave", "CC0-1.0") in show.sources
    start, end, _ = show.acts[0]
    inside = (times > start + 1.0) & (times < end - 1.0)
    speed = np.linalg.norm(np.gradient(show.floor_xy, axis=0), axis=1) * 30.0
    assert speed[inside].max() < 0.05 and speed[times < start - 0.7].min() > 0.3  # stands still, walked before


def test_a_held_phone_lies_against_the_palm_and_moves_rigidly_with_the_hand(body):
    from dr_render.assembly import meshes
    from dr_render.assembly.people import props
    from dr_render.assembly.types import Mesh

    held = props.holding_phone(body, "Right")
    phone = np.arange(len(body.mesh.vertices), len(held.mesh.vertices))
    assert len(phone) == 8 and np.all(held.mesh.face_material[len(body.mesh.faces):] == props.PHONE_SLOT)
    corners = held.mesh.vertices[phone]
    extent = sorted(np.linalg.svd(corners - corners.mean(axis=0), full_matrices=False)[1] / np.sqrt(2.0))
    np.testing.assert_allclose(extent, sorted(props.PHONE_SIZE_M), atol=1e-9)  # a box of the phone's size, not flat
    hand = held.skeleton.index("RightHand")
    skin_of_hand = body.mesh.vertices[body.weights[:, hand] > 0.5]
    faces = held.mesh.faces[len(body.mesh.faces):]
    surface = meshes.surface_points(Mesh(held.mesh.vertices[phone], faces - phone[0], np.zeros(len(faces), int)), 0.005)
    gap = np.linalg.norm(surface[:, None] - skin_of_hand[None], axis=2).min()
    assert 0.002 < gap < 0.02  # against the palm, not in it
    style = gait.sample_gait_style(np.random.default_rng(0))
    times = frame_times(60, 30.0)
    show = locomotion.walk_only(held.skeleton, style, 1.0, times, 30.0)
    posed = posed_vertices(held, show.rotations, show.root, 30.0)
    verts = posed[:, phone]
    edges = np.linalg.norm(verts[:, :, None] - verts[:, None], axis=3)
    assert np.abs(edges - edges[0]).max() < 1e-9  # rigid
    palm = posed[:, np.flatnonzero(held.weights[:, hand] > 0.999)[:20]]  # skin that follows the hand alone
    assert np.ptp(palm[:, 0, 0] - show.floor_xy[:, 0]) > 0.1  # the hand swings ...
    assert np.ptp(np.linalg.norm(verts.mean(axis=1)[:, None] - palm, axis=2), axis=0).max() < 1e-9  # ... the phone with it
