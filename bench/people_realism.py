"""How the people are dressed, and how their clothes sit and move: the figures of docs/PEOPLE.md.

Casts: the people of ``--seeds`` seeds of ``--scenes`` (assembled as a sequence would be):
garment types seen, the share of people wearing a simulated garment, the share of patterned
garments, the hair styles seen and the strands per head. Faces: 60 people's blinks per minute and the longest stretch without one, and how far
a talking mouth opens and closes, and how often the eyes move. Fit and motion: ``--people`` stock people walking ``--frames`` frames in a straight
line: the median ease of fitted tops over the torso (garment to the nearest skin point, cm), the
90th percentile swing of loose hems about where their skinned garment would put them relative
to the hips (cm), the deepest garment vertex inside the posed body in any tenth frame (mm: the
distance to the nearest point on the skin's triangles, signed by the skin's pseudonormal there: fitted
cloth against the skin but the hands, which may be in a pocket, leaving out points whose nearest
skin is on the rim where the hands are cut off; swinging cloth against all of it; with and
without the collider;
the skin's own overlap, where the skinning swings the arm into the torso, is printed beside it)
and the seconds to pose a person (skinning, folds, the collider and the cloth) per sequence.

With ``--render SCENE SEED``: the preview preset's seconds per stereo frame of that sequence,
with its assembly (cloth and hair included) spread over the frames, the people's vertices and the
process's peak memory, for the before/after comparison (run it on an idle machine, and on the older
commit with the same command).

Usage: .venv/bin/python bench/people_realism.py [--scenes office_2 frl_apartment_1 hotel_0]
       [--seeds 20] [--people 24] [--frames 300] [--render office_2 1]
"""

from __future__ import annotations

import argparse
import collections
import resource
import time
from dataclasses import replace

import numpy as np
from scipy.spatial import cKDTree

from dr_render.assembly import assemble, frame_times
from dr_render.assembly.actors import PACE_RANGE, posed_vertices
from dr_render.assembly.people import clothing, collider, eyes, faces, gait, garments, human_body
from dr_render.assembly.people.retarget import skin
from dr_render.assembly import locomotion
from dr_render.spec import load_spec


def cast_figures(scenes: list[str], seeds: int) -> None:
    types, patterned, garments_seen, simulated, people = collections.Counter(), 0, 0, 0, 0
    styles, strands = collections.Counter(), collections.defaultdict(list)
    for scene in scenes:
        for seed in range(seeds):
            assembled = assemble(load_spec(scene), seed, 2, 30.0)
            for record in assembled.params["actors"]:
                if "outfit" not in record:
                    continue
                worn = record["outfit"]["garments"]
                people += 1
                styles[record["hair"]["style"]] += 1
                strands[record["hair"]["style"]].append(record["hair"]["strands"])
                simulated += any(g["simulated"] for g in worn)
                for g in worn:
                    types[g["type"]] += 1
                    if g["type"] not in ("sneakers", "boots", "flats"):
                        garments_seen += 1
                        patterned += g["pattern"] != "solid"
    print(f"casts: {people} people in {len(scenes)} scenes x {seeds} seeds")
    print(f"  garment types seen: {len(types)} ({', '.join(f'{k} {v}' for k, v in types.most_common())})")
    print(f"  people with a simulated garment: {simulated / max(people, 1):.0%}")
    print(f"  patterned garments (shoes left out): {patterned / max(garments_seen, 1):.0%}")
    print(f"  hair styles seen: {len(styles)} ({', '.join(f'{k} {v}' for k, v in styles.most_common())})")
    print(f"  strands per head: fewest {min(min(v) for v in strands.values())}, "
          + ", ".join(f"{k} {int(np.median(v))}" for k, v in sorted(strands.items())))


def _posed_skin(shape: human_body.BodyShape, rotations, root, lift) -> tuple[np.ndarray, np.ndarray]:
    """(T, S, 3) the undressed body's skin posed as the dressed one is, and its triangles."""
    group = human_body.load_base_mesh().vertex_groups["body"]
    triangles = human_body.triangulate(human_body.load_base_mesh().groups["body"])
    remap = np.full(len(shape.vertices), -1)
    remap[group] = np.arange(len(group))
    rest = shape.vertices[group] - [0.0, 0.0, lift]
    posed = skin(rest, shape.weights[group], _lifted(shape.skeleton, lift), rotations, root)
    return posed, remap[triangles]


def _lifted(skeleton: human_body.Skeleton, lift: float) -> human_body.Skeleton:
    return human_body.Skeleton(skeleton.names, skeleton.parents, skeleton.heads - [0, 0, lift],
                               skeleton.tails - [0, 0, lift])


def fit_figures(people: int, frames: int) -> None:
    fps = 30.0
    times = frame_times(frames, fps)
    ease, swings, deepest, sim_seconds, rims = [], [], [], [], []
    for seed in range(people):
        rng = np.random.default_rng(seed)
        params = human_body.sample_shape_params(rng)
        outfit = clothing.sample_outfit(rng, params)
        shape = human_body.build_shape(params)
        body = clothing.dress(shape, outfit)
        lift = float(body.skeleton.heads[0, 2] - shape.skeleton.heads[0, 2]) * -1.0
        skin_rest = shape.vertices[human_body.load_base_mesh().vertex_groups["body"]] - [0, 0, lift]
        for k, g in enumerate(outfit.garments):
            if g.kind.layer == "top" and not g.kind.loose:
                mine = body.mesh.vertices[body.garment == k]
                hips, chest = (body.skeleton.heads[body.skeleton.index(j), 2] for j in ("Hips", "Spine1"))
                torso = (mine[:, 2] > hips) & (mine[:, 2] < chest) & (np.abs(mine[:, 1]) < 0.13)
                ease.append(np.median(cKDTree(skin_rest).query(mine[torso])[0]))
        style = gait.sample_gait_style(rng)
        show = locomotion.walk_only(body.skeleton, style, float(rng.uniform(*PACE_RANGE)), times, fps)
        skinned = skin(body.mesh.vertices, body.weights, body.skeleton, show.rotations, show.root)
        correction = locomotion.floor_correction(skinned[:, body.sole_vertices, 2].min(axis=1))
        skinned[:, :, 2] += correction[:, None]
        started = time.perf_counter()
        moved = posed_vertices(body, show.rotations, show.root, fps)
        sim_seconds.append(time.perf_counter() - started)
        hems = np.flatnonzero(body.freedom > 0.8)
        if len(hems):
            walking = slice(int(fps), None)  # after the first second's start
            swings.append(np.percentile(np.linalg.norm(moved[walking, hems] - skinned[walking, hems], axis=2), 90))
        posed_skin, skin_triangles = _posed_skin(shape, show.rotations, show.root, lift)
        posed_skin[:, :, 2] += correction[:, None]
        swinging = body.freedom[body.collider.garment_vertices] > 0
        # Fitted cloth against the skin but the hands (a hand may be in a pocket), swinging cloth against all of it.
        kept_out = [(body.collider.garment_vertices[~swinging], body.collider.skin_faces(hands=False)),
                    (body.collider.garment_vertices[swinging], body.collider.skin_faces(hands=True))]
        covered = posed_vertices(replace(body, collider=None), show.rotations, show.root, fps)  # skinning alone
        collider_skin = skin(body.collider.rest, body.collider.weights, body.skeleton, show.rotations, show.root)
        collider_skin[:, :, 2] += correction[:, None]
        depth, rim = {"any": 0.0, "skin": 0.0, "bare": 0.0}, 0
        for t in range(0, len(times), 10):
            for name, vertices in (("any", moved), ("bare", covered)):
                for points, triangles in kept_out:
                    if len(points):
                        inside = collider.depth_inside(vertices[t, points], collider_skin[t], triangles)
                        depth[name] = max(depth[name], float(np.nanmax(inside)))
                        rim += int(np.isnan(inside).sum()) if name == "any" else 0
            normals = human_body.vertex_normals(posed_skin[t], skin_triangles)
            tree = cKDTree(posed_skin[t])
            # The skin's own overlap (the skinning swings the arm into the torso), for reference: skin
            # points inside the skin of a neighbour within 2 cm that faces them.
            other = tree.query(posed_skin[t], k=12)[1][:, 1:]
            gap = posed_skin[t][:, None] - posed_skin[t][other]
            inside = -np.einsum("ikj,ikj->ik", gap, normals[other])
            depth["skin"] = max(depth["skin"], float(np.where(np.linalg.norm(gap, axis=2) < 0.02, inside, 0).max()))
        deepest.append(depth)
        rims.append(rim / len(range(0, len(times), 10)))
    print(f"fit and motion: {people} people walking {frames} frames")
    print(f"  median torso ease of fitted tops: {100 * np.median(ease):.2f} cm (over {len(ease)} tops)")
    print(f"  loose hems' swing, 90th percentile while walking: {100 * np.median(swings):.1f} cm "
          f"(median over {len(swings)} people; lowest {100 * np.min(swings):.1f} cm)" if swings else "  no loose hems")
    for name, what in (("any", "deepest garment vertex inside the skin (fitted cloth: hands left out)"),
                       ("bare", "the same, skinned without the collider"),
                       ("skin", "for reference, the skin inside its own skin (the skinning's overlap)")):
        figures = [d[name] for d in deepest]
        print(f"  {what}: {1000 * np.max(figures):.1f} mm (median person {1000 * np.median(figures):.1f} mm, "
              f"90th percentile {1000 * np.percentile(figures, 90):.1f} mm)")
    print(f"  garment points left out of the measure, their nearest skin on the rim of the skin cut at the wrists: "
          f"{np.mean(rims):.1f} a frame (of {len(body.collider.garment_vertices)} or so)")
    print(f"  posing the dressed body (skinning, folds, collider, cloth): {np.mean(sim_seconds):.2f} s per person "
          f"per {frames}-frame sequence")


def face_figures(people: int) -> None:
    """Blinks and speech of ``people`` faces over a minute, one talking for 5 s of it."""
    fps, talk = 30.0, [{"start_s": 20.0, "end_s": 25.0, "clip": "talk"}]
    times = frame_times(int(60 * fps), fps)
    rates, gaps, opening, fixations, still = [], [], [], [], []
    for seed in range(people):
        gaze = eyes.look(np.random.default_rng([seed, 1]), times, talk)
        fixations.append(len(gaze.fixations))
        still.append(np.mean(np.degrees(np.hypot(*np.diff(gaze.angles, axis=0).T)) * fps < 30.0))
        performance = faces.perform(np.random.default_rng(seed), times, talk)
        blinks = np.asarray(performance.blinks)
        rates.append(len(blinks))
        gaps.append(np.diff(np.concatenate([[0], blinks, [len(times) - 1]])).max() / fps)
        mouth = performance.weights[(times > 20.3) & (times < 24.7), faces.UNITS.index("mouth-open")]
        opening.append(np.ptp(mouth))
    print(f"faces: {people} people over 60 s")
    print(f"  blinks per minute: median {np.median(rates):.0f} (lowest {min(rates)}, highest {max(rates)}); "
          f"longest time without one {max(gaps):.1f} s")
    print(f"  talking mouth's opening range (mouth-open unit weight): median {np.median(opening):.2f} "
          f"(lowest {min(opening):.2f})")
    print(f"  eyes: fixations per minute median {np.median(fixations):.0f} (lowest {min(fixations)}, highest "
          f"{max(fixations)}); share of frames the eyes are still (under 30 degrees a second) {np.mean(still):.2f}")


def render_figures(scene: str, seed: int) -> None:
    import tempfile

    from dr_render.pipeline import plan_sequence, render_sequence
    from dr_render.settings import settings_for

    settings = settings_for("preview")
    started = time.perf_counter()
    plan = plan_sequence(scene, seed, settings)
    assembled = time.perf_counter() - started
    with tempfile.TemporaryDirectory() as out:
        report = render_sequence(plan, settings, out, progress=False, preview=False)
    frames = report.frames_rendered
    vertices = sum(a.vertex_frames.shape[1] for a in plan.scene.actors if a.category == "person")
    print(f"preview render of {scene} seed {seed}: {frames} stereo frames, assembly {assembled:.1f} s, "
          f"{(assembled + report.wall_seconds) / frames:.2f} s per frame in all ({report.render_seconds / frames:.2f} s "
          f"of it Cycles'); people's vertices {vertices}, peak memory of this process "
          f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2 ** 20:.2f} GiB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", nargs="+", default=["office_2", "frl_apartment_1", "hotel_0"])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--people", type=int, default=24)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--render", nargs=2, metavar=("SCENE", "SEED"), help="only time a preview render")
    args = parser.parse_args()
    if args.render:
        render_figures(args.render[0], int(args.render[1]))
        return
    print("garment types known:", len([g for g in garments.GARMENT_TYPES if g != "briefs"]))
    cast_figures(args.scenes, args.seeds)
    face_figures(60)
    fit_figures(args.people, args.frames)


if __name__ == "__main__":
    main()
