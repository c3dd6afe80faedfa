"""Flow on a deforming actor equals the motion of its skinned surface points, projected
through the cameras: an oracle independent of Cycles' vector pass."""

from dataclasses import replace

import numpy as np
import pytest
from helpers import TINY, locate_on_triangles

from dr_render.cameras import pixel_grid, project, unproject
from dr_render.pipeline import plan_sequence, render_sequence
from dr_render.io.sequence import Sequence

pytestmark = pytest.mark.render


def test_deforming_actor_flow_matches_projected_vertex_motion(tmp_path):
    settings = replace(TINY, width=96, height=72)
    plan = plan_sequence("room_0", 9, settings, n_actors=1)  # a person walking 3 cm a frame
    render_sequence(plan, settings, tmp_path, progress=False)
    seq = Sequence(tmp_path)
    actor = plan.scene.actors[0]
    checked = 0
    for view in ("left", "right"):
        for frame, kind, other in ((1, "flow_fwd", 2), (1, "flow_bwd", 0)):
            mask = seq.load(view, "mask", frame)  # silhouettes included: ground truth is single-sample
            if mask.sum() < 20:
                continue
            depth = seq.load(view, "depth", frame)
            points = unproject(depth, seq.K, seq.cam2world(view, frame))[mask]
            face, bary, dist = locate_on_triangles(points, actor.vertex_frames[frame + 1][actor.rest.faces])
            assert np.percentile(dist, 95) < 1e-3, "depth must put actor pixels on the actor's surface"
            tri_other = actor.vertex_frames[other + 1][actor.rest.faces[face]]  # (P, 3, 3)
            moved = np.einsum("pk,pkj->pj", bary, tri_other)
            uv, _ = project(moved, seq.K, seq.world2cam(view, other))
            expected = uv - pixel_grid(settings.width, settings.height)[mask]
            flow = seq.load(view, kind, frame)[mask]
            err = np.linalg.norm(flow - expected, axis=1)
            # The actor's own motion must matter: it differs from the static-scene flow.
            static_uv, _ = project(points, seq.K, seq.world2cam(view, other))
            own_motion = np.linalg.norm(uv - static_uv, axis=1)
            assert own_motion.mean() > 0.1  # 10x the mean error allowed below
            good = dist < 1e-3
            assert err[good].mean() < 0.01, f"{view} {kind}: mean {err[good].mean():.4f} px"
            # Hair strands are ribbons a fraction of a pixel wide, several within a millimetre of a
            # pixel's depth point: which one the pixel shows is not told by its depth, so the
            # worst pixel is judged off them.
            strands = actor.rest.face_material[face] == actor.materials.index(f"{actor.name}_strands")
            assert err[good & ~strands].max() < 0.05
            checked += 1
    assert checked >= 2
