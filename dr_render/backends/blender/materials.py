"""Procedural Cycles materials from assembly's ``Material`` records.

Every pattern is driven by the mesh's ``rest_position`` attribute, so textures stay glued
to deforming surfaces (flow can be checked photometrically) and need no UV maps.
"""

from __future__ import annotations

import hashlib
import tempfile
from pathlib import Path

from ...assembly.types import GARMENT_BACK_U, GARMENT_FABRICS, Material, TextureRef
from ...io.archives import read_member

REST_ATTRIBUTE = "rest_position"
COLOR_ATTRIBUTE = "vertex_color"
TINT_ATTRIBUTE = "skin_tint"  # per-vertex offsets of the skin's colour (people.skin); absent reads as none
SKIN_TONE_M, SKIN_TONE_CONTRAST = 0.06, 0.12  # the broad unevenness of a skin's tone (blotches a few cm across)
# Per-vertex world positions of the same surface point one frame later / earlier, written
# into AOVs of the single-sample ground-truth layer (scene flow and occlusion come from them).
NEXT_ATTRIBUTE, PREV_ATTRIBUTE = "next_position", "prev_position"
NORMAL_AOV = "normal_world"
# Per-face instance id (a float attribute, exact for ids below 2**24), written into an AOV: the
# static objects share one Blender mesh (scene_builder), so Cycles' object index cannot tell them apart.
INSTANCE_ATTRIBUTE = "instance_id"
GROUND_TRUTH_AOVS = {NEXT_ATTRIBUTE: "COLOR", PREV_ATTRIBUTE: "COLOR", NORMAL_AOV: "COLOR", INSTANCE_ATTRIBUTE: "VALUE"}


def _ground_truth_aovs(nodes, links) -> None:
    """AOV outputs every material carries: neighbouring-frame positions of the surface point,
    its geometric (unbumped, smooth-interpolated) world normal and its instance id."""
    for name, value, aov_input in ((NEXT_ATTRIBUTE, "Vector", "Color"), (PREV_ATTRIBUTE, "Vector", "Color"),
                                   (INSTANCE_ATTRIBUTE, "Fac", "Value")):
        attr = nodes.new("ShaderNodeAttribute")
        attr.attribute_type = "GEOMETRY"
        attr.attribute_name = name
        out = nodes.new("ShaderNodeOutputAOV")
        out.aov_name = name
        links.new(attr.outputs[value], out.inputs[aov_input])
    geometry = nodes.new("ShaderNodeNewGeometry")
    out = nodes.new("ShaderNodeOutputAOV")
    out.aov_name = NORMAL_AOV
    links.new(geometry.outputs["Normal"], out.inputs["Color"])


def _ramp(nodes, links, fac_socket, low, high, lo_pos=0.0, hi_pos=1.0):
    ramp = nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].position = lo_pos
    ramp.color_ramp.elements[0].color = (*low, 1.0)
    ramp.color_ramp.elements[1].position = hi_pos
    ramp.color_ramp.elements[1].color = (*high, 1.0)
    links.new(fac_socket, ramp.inputs["Factor"])
    return ramp.outputs["Color"]


def _bands(nodes, links, coords, direction: str, scale: float, distortion: float, detail: float):
    wave = nodes.new("ShaderNodeTexWave")
    wave.wave_type = "BANDS"
    wave.bands_direction = direction
    wave.inputs["Scale"].default_value = scale
    wave.inputs["Distortion"].default_value = distortion
    wave.inputs["Detail"].default_value = detail
    links.new(coords, wave.inputs["Vector"])
    return wave


def _noise(nodes, links, coords, scale: float, detail: float):
    noise = nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = scale
    noise.inputs["Detail"].default_value = detail
    noise.inputs["Roughness"].default_value = 0.6
    links.new(coords, noise.inputs["Vector"])
    return noise.outputs["Factor"]


GRAIN_SIZE_M = 0.03  # of plaster, paper and paint: a few pixels across at the preview size
# Peak-to-peak contrast of the grain, by material kind: plaster and paper show it most; paint
# on wood or metal and the pores of bare wood less; glazed tiles and photographed textures (which have their own) only a
# touch, where their pixels are coarser than the camera's.
GRAIN_CONTRAST = {"plaster": 0.4, "wallpaper": 0.45, "paint": 0.3, "wood": 0.2, "planks": 0.2, "tile": 0.2,
                  "image": 0.2, "carpet": 0.3, "finish": 0.15}
PLANK_LENGTH_M = 1.2  # of a floor board; rows are staggered by a third of it
PLANK_JOINT_M = 0.002  # the dark gap between boards
PILE_SHADING_M, PILE_SHADING_CONTRAST = 0.12, 0.3  # patches where a carpet's pile lies one way or the other
# Walls and ceilings (plaster, paper) also vary at a scale coarser than the grain: the strokes
# of the trowel or the roller, the clouding of a paper's print. A wall a few metres off spans
# 1-2 cm a pixel at the preview size, where the 3 cm grain alone blurs to a flat colour.
STROKE_SIZE_M, STROKE_CONTRAST = 0.1, 0.25


def _grained(nodes, links, coords, colour, contrast: float, size_m: float = GRAIN_SIZE_M):
    """``colour`` times a fine grain (1 +- contrast / 2 at the noise's extremes): the roughcast
    of plaster, the fibre of paper, the roller marks of paint, which no real surface is
    without, and which give stereo and flow a texture to match on what would otherwise be a
    flat colour."""
    grain = _noise(nodes, links, coords, 1.0 / size_m, 6.0)
    lo, hi = 1.0 - contrast / 2, 1.0 + contrast / 2
    return _multiplied(nodes, links, colour, _ramp(nodes, links, grain, (lo, lo, lo), (hi, hi, hi), 0.3, 0.7))


def _multiplied(nodes, links, colour, factor):
    """The product of two colour sockets."""
    mix = nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.blend_type = "MULTIPLY"
    mix.inputs["Factor"].default_value = 1.0
    a, b = (x for x in mix.inputs if x.type == "RGBA")  # the sockets of the colour mode (names repeat per mode)
    links.new(colour, a)
    links.new(factor, b)
    return next(x for x in mix.outputs if x.type == "RGBA")


def _pattern(nodes, links, material: Material, coords):
    """(colour socket, height socket) of the material's pattern."""
    scale = 1.0 / material.pattern_scale_m
    low, high = material.secondary_color, material.base_color
    kind = material.kind
    if kind in ("wood", "hair"):  # wood grain along x; hair: fine strands running down the head
        wave = _bands(nodes, links, coords, "X" if kind == "wood" else "Y", scale, 6.0 if kind == "wood" else 2.0,
                      3.0 if kind == "wood" else 4.0)
        colour = _ramp(nodes, links, wave.outputs["Factor"], low, high)
        if kind == "wood":  # the pores and fibres between the growth rings
            colour = _grained(nodes, links, coords, colour, GRAIN_CONTRAST[kind])
        return colour, wave.outputs["Factor"]
    if kind == "planks":  # a board floor: staggered boards, each its own tone, grain along them, dark joints
        boards = nodes.new("ShaderNodeTexBrick")
        boards.offset, boards.offset_frequency = 1.0 / 3.0, 1
        boards.inputs["Scale"].default_value = 1.0
        boards.inputs["Brick Width"].default_value = PLANK_LENGTH_M
        boards.inputs["Row Height"].default_value = material.pattern_scale_m
        boards.inputs["Mortar Size"].default_value = PLANK_JOINT_M
        boards.inputs["Bias"].default_value = 0.0
        boards.inputs["Color1"].default_value = (*high, 1.0)
        boards.inputs["Color2"].default_value = (*[0.5 * (a + b) for a, b in zip(low, high)], 1.0)
        boards.inputs["Mortar"].default_value = (*[0.4 * c for c in low], 1.0)
        links.new(coords, boards.inputs["Vector"])
        rings = _bands(nodes, links, coords, "X", 1.0 / material.pattern_scale_m, 6.0, 3.0)
        figure = _ramp(nodes, links, rings.outputs["Factor"], (0.8, 0.8, 0.8), (1.0, 1.0, 1.0))
        colour = _multiplied(nodes, links, boards.outputs["Color"], figure)
        colour = _grained(nodes, links, coords, colour, GRAIN_CONTRAST[kind])
        return colour, _math(nodes, links, "MULTIPLY", boards.outputs["Factor"], -1.0)  # the joints sunk
    if kind == "wallpaper":  # vertical stripes on every wall: bands across x + y, none along z
        flat = nodes.new("ShaderNodeVectorMath")
        flat.operation = "MULTIPLY"
        flat.inputs[1].default_value = (1.0, 1.0, 0.0)
        links.new(coords, flat.inputs[0])
        wave = _bands(nodes, links, flat.outputs["Vector"], "DIAGONAL", scale / 4.0, 0.3, 1.0)
        wave.wave_profile = "SIN"
        stripes = _ramp(nodes, links, wave.outputs["Factor"], low, high, 0.45, 0.55)
        stripes = _grained(nodes, links, coords, stripes, STROKE_CONTRAST, STROKE_SIZE_M)
        return _grained(nodes, links, coords, stripes, GRAIN_CONTRAST[kind]), wave.outputs["Factor"]
    if kind == "print":  # a printed page: lines of words in ink (secondary colour) on paper (base colour)
        return _printed(nodes, links, coords, material.pattern_scale_m, high, low)
    if kind == "tile":
        brick = nodes.new("ShaderNodeTexBrick")
        brick.offset = 0.0
        brick.inputs["Scale"].default_value = 1.0 / material.pattern_scale_m / 2.0
        brick.inputs["Brick Width"].default_value = 1.0
        brick.inputs["Row Height"].default_value = 1.0
        brick.inputs["Mortar Size"].default_value = 0.015
        brick.inputs["Color1"].default_value = (*high, 1.0)
        brick.inputs["Color2"].default_value = (*[c * 0.9 for c in high], 1.0)
        brick.inputs["Mortar"].default_value = (*low, 1.0)
        links.new(coords, brick.inputs["Vector"])
        return _grained(nodes, links, coords, brick.outputs["Color"], GRAIN_CONTRAST[kind]), brick.outputs["Factor"]
    if kind == "plaster":  # painted plaster: broad mottling of the paint over the grain of the plaster
        mottle = _noise(nodes, links, coords, scale, 4.0)
        colour = _ramp(nodes, links, mottle, low, high, 0.3, 0.7)
        colour = _grained(nodes, links, coords, colour, STROKE_CONTRAST, STROKE_SIZE_M)
        return _grained(nodes, links, coords, colour, GRAIN_CONTRAST[kind]), mottle
    noise = nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = scale
    noise.inputs["Detail"].default_value = 8.0 if kind in ("fabric", "carpet", "skin") else 4.0
    noise.inputs["Roughness"].default_value = 0.6
    links.new(coords, noise.inputs["Vector"])
    # Paint keeps a gentle mottling; fabric and plastic show more contrast.
    lo_pos, hi_pos = (0.3, 0.7) if kind in ("paint", "metal", "skin") else (0.35, 0.65)
    colour = _ramp(nodes, links, noise.outputs["Factor"], low, high, lo_pos, hi_pos)
    if kind == "carpet":
        colour = _grained(nodes, links, coords, colour, PILE_SHADING_CONTRAST, PILE_SHADING_M)
    if kind in GRAIN_CONTRAST:
        colour = _grained(nodes, links, coords, colour, GRAIN_CONTRAST[kind])
    return colour, noise.outputs["Factor"]


def _math(nodes, links, operation: str, a, b):
    """``a`` (a socket) ``operation`` ``b`` (a socket or a number)."""
    node = nodes.new("ShaderNodeMath")
    node.operation = operation
    links.new(a, node.inputs[0])
    if isinstance(b, (int, float)):
        node.inputs[1].default_value = b
    else:
        links.new(b, node.inputs[1])
    return node.outputs["Value"]


def _printed(nodes, links, coords, line_m: float, paper, ink):
    """(colour, height) of text on a page hung upright: horizontal lines ``line_m`` apart, ink on
    0.45 of each line's height, broken into words by a noise stretched along the line."""
    z = nodes.new("ShaderNodeSeparateXYZ")
    links.new(coords, z.inputs["Vector"])
    phase = _math(nodes, links, "FRACT", _math(nodes, links, "MULTIPLY", z.outputs["Z"], 1.0 / line_m), 0.0)
    on_line = _math(nodes, links, "LESS_THAN", phase, 0.45)
    stretch = nodes.new("ShaderNodeVectorMath")
    stretch.operation = "MULTIPLY"
    stretch.inputs[1].default_value = (1.0 / (2.0 * line_m), 1.0 / (2.0 * line_m), 1.0 / (0.2 * line_m))
    links.new(coords, stretch.inputs[0])
    words = _math(nodes, links, "GREATER_THAN", _noise(nodes, links, stretch.outputs["Vector"], 1.0, 2.0), 0.42)
    ink_here = _math(nodes, links, "MULTIPLY", on_line, words)
    return _ramp(nodes, links, ink_here, paper, ink), ink_here


DADO_BOARD_M, DADO_RAIL_M = 0.11, 0.05  # width of a panelling board; height of the rail above them


def _mixed(nodes, links, data_type: str, factor, a, b):
    """``a`` where ``factor`` is 0, ``b`` where it is 1 (a socket each, or an RGB constant for ``b``)."""
    mix = nodes.new("ShaderNodeMix")
    mix.data_type = data_type
    kind = "RGBA" if data_type == "RGBA" else "VALUE"
    links.new(factor, mix.inputs["Factor"])
    x, y = (s for s in mix.inputs if s.name in ("A", "B") and s.type == kind)
    links.new(a, x)
    if isinstance(b, tuple):
        y.default_value = (*b, 1.0)
    else:
        links.new(b, y)
    return next(s for s in mix.outputs if s.type == kind)


def _dado(nodes, links, coords, upper_colour, upper_height, material: Material):
    """The wall's (colour, height) with a panelled dado: below ``material.dado_m``, vertical
    tongue-and-groove boards (dark 6 mm grooves, the fine grain of paint), topped by a rail a
    shade lighter; above it the wall's own pattern. Shading only: the wall stays one plane."""
    xyz = nodes.new("ShaderNodeSeparateXYZ")
    links.new(coords, xyz.inputs["Vector"])
    along = _math(nodes, links, "ADD", xyz.outputs["X"], xyz.outputs["Y"])  # x on some walls, y on the others
    phase = _math(nodes, links, "FRACT", _math(nodes, links, "MULTIPLY", along, 1.0 / DADO_BOARD_M), 0.0)
    groove = _math(nodes, links, "LESS_THAN", phase, 0.006 / DADO_BOARD_M)
    rail = _math(nodes, links, "GREATER_THAN", xyz.outputs["Z"], material.dado_m - DADO_RAIL_M)
    boards = _ramp(nodes, links, groove, material.dado_color, tuple(c * 0.45 for c in material.dado_color))
    lighter = tuple(min(1.0, c * 1.1) for c in material.dado_color)
    panelled = _mixed(nodes, links, "RGBA", rail, boards, lighter)
    panelled = _grained(nodes, links, coords, panelled, GRAIN_CONTRAST["paint"])
    below = _math(nodes, links, "LESS_THAN", xyz.outputs["Z"], material.dado_m)
    relief = _math(nodes, links, "GREATER_THAN", phase, 0.006 / DADO_BOARD_M)  # 0 in a groove
    return (_mixed(nodes, links, "RGBA", below, upper_colour, panelled),
            _mixed(nodes, links, "FLOAT", below, upper_height, relief))


# Each garment fabric: (size of its fine structure in m, its contrast, bump strength, sheen weight).
# The structure sits at its true size (a knit's wales, a twill's diagonals, a leather's grain):
# at the preview size most of it is under a pixel and shows as the fabric's shading and texture.
WEAVE = {"jersey": (0.0015, 0.12, 0.25, 0.3), "cotton": (0.001, 0.1, 0.2, 0.1), "denim": (0.002, 0.22, 0.35, 0.0),
         "wool": (0.005, 0.22, 0.5, 0.5), "fleece": (0.006, 0.12, 0.3, 0.8), "leather": (0.0015, 0.1, 0.3, 0.0),
         "synthetic": (0.004, 0.08, 0.15, 0.1)}
# The broader unevenness of each fabric (heather, slubs, a denim's streaks, a leather's creases):
# (size along u, size along v, contrast). Denim's streaks run along the leg.
SLUB = {"jersey": (0.02, 0.02, 0.1), "cotton": (0.03, 0.03, 0.08), "denim": (0.004, 0.06, 0.3),
        "wool": (0.012, 0.012, 0.18), "fleece": (0.015, 0.015, 0.14), "leather": (0.025, 0.025, 0.2),
        "synthetic": (0.04, 0.04, 0.1)}
STITCH_M = 0.003  # the width of a stitched seam line
POCKET_BOTTOM_V, POCKET_TOP_V = -0.1, 0.035  # a back pocket's edges, metres up from the hip joints


def _uv(nodes):
    node = nodes.new("ShaderNodeUVMap")
    node.uv_map = "UVMap"
    return node.outputs["UV"]


def _uv_axes(nodes, links, uv):
    xyz = nodes.new("ShaderNodeSeparateXYZ")
    links.new(uv, xyz.inputs["Vector"])
    return xyz.outputs["X"], xyz.outputs["Y"]


def _stripe(nodes, links, value, period: float, duty: float, phase: float = 0.0):
    """1 on the first ``duty`` of every ``period`` of ``value``, else 0."""
    scaled = _math(nodes, links, "ADD", _math(nodes, links, "MULTIPLY", value, 1.0 / period), phase)
    cycle = _math(nodes, links, "FRACT", scaled, 0.0)
    return _math(nodes, links, "LESS_THAN", cycle, duty)


def _within(nodes, links, value, low: float, high: float):
    return _math(nodes, links, "MULTIPLY", _math(nodes, links, "GREATER_THAN", value, low),
                 _math(nodes, links, "LESS_THAN", value, high))


def _motif(nodes, links, material: Material, uv):
    """0..1 share of the print's ink at each point, on the garment's coordinates (metres)."""
    u, v = _uv_axes(nodes, links, uv)
    r = material.pattern_scale_m
    motif = material.motif
    if motif == "stripes":  # round the body (and round a sleeve)
        return _stripe(nodes, links, v, r, 0.42)
    if motif == "pinstripes":  # fine lines down the garment (and down a leg)
        return _stripe(nodes, links, u, r, 0.12)
    if motif == "checks":  # gingham: half where one band crosses, full where both do
        return _math(nodes, links, "MULTIPLY", _math(nodes, links, "ADD", _stripe(nodes, links, u, r, 0.5),
                                                     _stripe(nodes, links, v, r, 0.5)), 0.5)
    if motif == "plaid":  # broad bands both ways, half strength, with a thin full-strength line between
        broad = _math(nodes, links, "ADD", _stripe(nodes, links, u, r, 0.3), _stripe(nodes, links, v, r, 0.3))
        line = _math(nodes, links, "MAXIMUM", _stripe(nodes, links, u, r, 0.06, 0.5),
                     _stripe(nodes, links, v, r, 0.06, 0.5))
        return _math(nodes, links, "MINIMUM", _math(nodes, links, "ADD", _math(nodes, links, "MULTIPLY", broad, 0.35),
                                                    line), 1.0)
    if motif in ("dots", "florals"):
        cells = nodes.new("ShaderNodeTexVoronoi")
        cells.inputs["Scale"].default_value = 1.0 / r
        cells.inputs["Randomness"].default_value = 0.0 if motif == "dots" else 0.9
        if motif == "florals":  # petals: the cells' distance warped by a fine noise
            warp = nodes.new("ShaderNodeVectorMath")
            warp.operation = "ADD"
            links.new(uv, warp.inputs[0])
            links.new(_noise(nodes, links, uv, 3.0 / r, 2.0), warp.inputs[1])
            links.new(warp.outputs["Vector"], cells.inputs["Vector"])
        else:
            links.new(uv, cells.inputs["Vector"])
        return _math(nodes, links, "LESS_THAN", cells.outputs["Distance"], 0.22 if motif == "dots" else 0.38)
    if motif == "graphic":  # a print on the chest of the front panel: blotches of ink inside a frame
        inside = _math(nodes, links, "MULTIPLY", _within(nodes, links, u, -r / 2, r / 2),
                       _within(nodes, links, v, -0.9 * r, 0.1 * r))
        blotch = _math(nodes, links, "GREATER_THAN", _noise(nodes, links, uv, 6.0 / r, 3.0), 0.5)
        frame = _math(nodes, links, "LESS_THAN", _math(nodes, links, "MULTIPLY",  # 1 outside the inner box
                                                       _within(nodes, links, u, -0.42 * r, 0.42 * r),
                                                       _within(nodes, links, v, -0.82 * r, 0.02 * r)), 0.5)
        return _math(nodes, links, "MULTIPLY", inside, _math(nodes, links, "MAXIMUM", blotch, frame))
    return None


def _trim(nodes, links, material: Material, uv):
    """(0..1 share of stitching or hardware, its colour) of the garment's trim, or None."""
    u, v = _uv_axes(nodes, links, uv)
    trim = material.trim
    if trim == "buttons":  # a placket down the front's middle with buttons every 9 cm
        button = _math(nodes, links, "MULTIPLY", _within(nodes, links, u, -0.006, 0.006),
                       _stripe(nodes, links, v, 0.09, 0.13))
        placket = _math(nodes, links, "MULTIPLY", _within(nodes, links, _math(nodes, links, "ABSOLUTE", u, 0.0),
                                                          0.014, 0.014 + STITCH_M / 2), 0.6)
        return _math(nodes, links, "MAXIMUM", button, placket), (0.75, 0.72, 0.66)
    if trim == "pocket":  # a hoodie's pouch: its stitched outline across the belly
        ring = _math(nodes, links, "SUBTRACT", _math(nodes, links, "MULTIPLY", _within(nodes, links, u, -0.13, 0.13),
                                                     _within(nodes, links, v, -0.42, -0.22)),
                     _math(nodes, links, "MULTIPLY", _within(nodes, links, u, -0.125, 0.125),
                           _within(nodes, links, v, -0.415, -0.225)))
        return _math(nodes, links, "MULTIPLY", ring, 0.7), (0.02, 0.02, 0.02)
    if trim == "pockets":  # back pockets on the seat (v up from the hips), stitched outlines in a lighter thread
        ring = None
        for lo, hi in ((GARMENT_BACK_U + 0.03, GARMENT_BACK_U + 0.16), (GARMENT_BACK_U - 0.16, GARMENT_BACK_U - 0.03)):
            outer = _math(nodes, links, "MULTIPLY", _within(nodes, links, u, lo, hi),
                          _within(nodes, links, v, POCKET_BOTTOM_V, POCKET_TOP_V))
            inner = _math(nodes, links, "MULTIPLY", _within(nodes, links, u, lo + STITCH_M, hi - STITCH_M),
                          _within(nodes, links, v, POCKET_BOTTOM_V + STITCH_M, POCKET_TOP_V - STITCH_M))
            one = _math(nodes, links, "SUBTRACT", outer, inner)
            ring = one if ring is None else _math(nodes, links, "MAXIMUM", ring, one)
        return ring, (0.55, 0.4, 0.2)
    return None


def _garment(nodes, links, material: Material, bsdf) -> None:
    """A garment's fabric: its print and trim on its own coordinates, its weave or knit at true size
    as colour and bump, its broader unevenness, and the sheen of knits and pile."""
    uv = _uv(nodes)
    colour = nodes.new("ShaderNodeRGB")
    colour.outputs[0].default_value = (*material.base_color, 1.0)
    colour = colour.outputs[0]
    ink = _motif(nodes, links, material, uv)
    if ink is not None:
        colour = _mixed(nodes, links, "RGBA", ink, colour, material.secondary_color)
    trim = _trim(nodes, links, material, uv)
    if trim is not None:
        colour = _mixed(nodes, links, "RGBA", trim[0], colour, trim[1])
    size, contrast, strength, sheen = WEAVE[material.kind]
    if material.kind == "denim":  # a twill: diagonal ribs
        weave = _bands(nodes, links, uv, "DIAGONAL", 1.0 / size, 0.5, 1.0).outputs["Factor"]
    elif material.kind in ("wool", "jersey"):  # knitted wales running down the garment
        weave = _bands(nodes, links, uv, "X", 1.0 / size, 0.3, 1.0).outputs["Factor"]
    elif material.kind == "leather":
        cells = nodes.new("ShaderNodeTexVoronoi")
        cells.inputs["Scale"].default_value = 1.0 / size
        links.new(uv, cells.inputs["Vector"])
        weave = cells.outputs["Distance"]
    else:  # plain weaves and pile: a fine noise
        weave = _noise(nodes, links, uv, 1.0 / size, 4.0)
    lo, hi = 1.0 - contrast / 2, 1.0 + contrast / 2
    colour = _multiplied(nodes, links, colour, _ramp(nodes, links, weave, (lo, lo, lo), (hi, hi, hi)))
    su, sv, slub_contrast = SLUB[material.kind]
    stretch = nodes.new("ShaderNodeVectorMath")
    stretch.operation = "MULTIPLY"
    stretch.inputs[1].default_value = (1.0 / su, 1.0 / sv, 1.0)
    links.new(uv, stretch.inputs[0])
    lo, hi = 1.0 - slub_contrast / 2, 1.0 + slub_contrast / 2
    slub = _noise(nodes, links, stretch.outputs["Vector"], 1.0, 3.0)
    colour = _multiplied(nodes, links, colour, _ramp(nodes, links, slub, (lo, lo, lo), (hi, hi, hi), 0.3, 0.7))
    links.new(colour, bsdf.inputs["Base Color"])
    bump = nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = strength
    bump.inputs["Distance"].default_value = 0.001
    links.new(weave, bump.inputs["Height"])
    links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    bsdf.inputs["Sheen Weight"].default_value = sheen
    bsdf.inputs["Sheen Roughness"].default_value = 0.4


SECONDARY_STRANDS = 0.3  # the share of a head's strands in the secondary colour
STRAND_ANISOTROPY = 0.85


def _strands(nodes, links, material: Material, bsdf) -> None:
    """Hair ribbons: each strand its colour (v: the strand's own number), lighter towards the tip
    (u), and a highlight stretched along it (the tangent follows u)."""
    u, v = _uv_axes(nodes, links, _uv(nodes))
    colour = nodes.new("ShaderNodeValToRGB")
    colour.color_ramp.interpolation = "CONSTANT"
    colour.color_ramp.elements[0].color = (*material.secondary_color, 1.0)
    colour.color_ramp.elements[1].position = SECONDARY_STRANDS
    colour.color_ramp.elements[1].color = (*material.base_color, 1.0)
    links.new(v, colour.inputs["Factor"])
    tip = _ramp(nodes, links, u, (0.75, 0.75, 0.75), (1.0, 1.0, 1.0))
    links.new(_multiplied(nodes, links, colour.outputs["Color"], tip), bsdf.inputs["Base Color"])
    tangent = nodes.new("ShaderNodeTangent")
    tangent.direction_type, tangent.uv_map = "UV_MAP", "UVMap"
    links.new(tangent.outputs["Tangent"], bsdf.inputs["Tangent"])
    bsdf.inputs["Anisotropic"].default_value = STRAND_ANISOTROPY


def _tinted_skin(nodes, links, coords, colour):
    """``colour`` times 1 + the mesh's tint (lips, flushed cheeks, knuckles), then an uneven tone
    a few centimetres across."""
    tint = nodes.new("ShaderNodeAttribute")
    tint.attribute_type, tint.attribute_name = "GEOMETRY", TINT_ATTRIBUTE
    gain = nodes.new("ShaderNodeVectorMath")
    gain.operation = "ADD"
    gain.inputs[1].default_value = (1.0, 1.0, 1.0)
    links.new(tint.outputs["Vector"], gain.inputs[0])
    tinted = _multiplied(nodes, links, colour, gain.outputs["Vector"])
    return _grained(nodes, links, coords, tinted, SKIN_TONE_CONTRAST, SKIN_TONE_M)


def _rest_position(nodes):
    attr = nodes.new("ShaderNodeAttribute")
    attr.attribute_type = "GEOMETRY"
    attr.attribute_name = REST_ATTRIBUTE
    return attr.outputs["Vector"]


def _load_image(bpy, ref: TextureRef):
    """A packed Blender image of the texture (read out of its zip archive when it is in one)."""
    name = "texture_" + hashlib.sha1(f"{ref.archive}:{ref.member}".encode()).hexdigest()[:16]
    image = bpy.data.images.get(name)
    if image is None:
        if not ref.member:
            image = bpy.data.images.load(ref.archive)
        else:
            with tempfile.TemporaryDirectory() as tmp:
                path = Path(tmp) / Path(ref.member).name
                path.write_bytes(read_member(ref.archive, ref.member))
                image = bpy.data.images.load(str(path))
                image.pack()
        image.name = name
    return image


def build_material(bpy, material: Material):
    mat = bpy.data.materials.new(material.name)
    tree = mat.node_tree
    nodes, links = tree.nodes, tree.links
    bsdf = nodes["Principled BSDF"]
    _ground_truth_aovs(nodes, links)
    if material.kind == "emissive":
        bsdf.inputs["Emission Color"].default_value = (*material.base_color, 1.0)
        bsdf.inputs["Emission Strength"].default_value = material.emission_strength
        bsdf.inputs["Base Color"].default_value = (*material.base_color, 1.0)
        return mat
    bsdf.inputs["Roughness"].default_value = material.roughness
    bsdf.inputs["Metallic"].default_value = material.metallic
    if material.kind == "skin":  # light scattering under the skin: no plastic look
        bsdf.inputs["Subsurface Weight"].default_value = 0.25
        bsdf.inputs["Subsurface Radius"].default_value = (0.012, 0.005, 0.003)
        bsdf.inputs["Subsurface Scale"].default_value = 0.3
    if material.kind in ("plain", "glass"):
        bsdf.inputs["Base Color"].default_value = (*material.base_color, 1.0)
        if material.kind == "glass":  # ground truth stays the glass's own: data passes come from the first hit
            bsdf.inputs["Transmission Weight"].default_value = material.transmission
            bsdf.inputs["IOR"].default_value = 1.45
        return mat
    if material.kind == "vertex_color":
        attr = nodes.new("ShaderNodeAttribute")
        attr.attribute_type = "GEOMETRY"
        attr.attribute_name = COLOR_ATTRIBUTE
        bsdf.inputs["Base Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        links.new(attr.outputs["Color"], bsdf.inputs["Emission Color"])
        bsdf.inputs["Emission Strength"].default_value = 1.0
        return mat
    if material.kind == "image":
        texture = nodes.new("ShaderNodeTexImage")
        texture.image = _load_image(bpy, material.texture)
        links.new(_grained(nodes, links, _rest_position(nodes), texture.outputs["Color"], GRAIN_CONTRAST["image"]),
                  bsdf.inputs["Base Color"])
        return mat
    if material.kind in GARMENT_FABRICS:
        _garment(nodes, links, material, bsdf)
        return mat
    if material.kind == "strands":
        _strands(nodes, links, material, bsdf)
        return mat
    coords = _rest_position(nodes)
    color, height = _pattern(nodes, links, material, coords)
    if material.kind == "skin":
        color = _tinted_skin(nodes, links, coords, color)
    if material.dado_m:
        color, height = _dado(nodes, links, coords, color, height, material)
    links.new(color, bsdf.inputs["Base Color"])
    bump = nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = (0.0 if material.kind == "print" else  # ink lies flat on the paper
                                             0.15 if material.kind in ("paint", "plaster", "metal", "plastic") else
                                             0.05 if material.kind == "finish" else 0.3)
    bump.inputs["Distance"].default_value = 0.002
    links.new(height, bump.inputs["Height"])
    links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    return mat
