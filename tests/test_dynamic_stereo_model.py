"""DynamicStereo as released: checkpoint compatibility, forward-pass quirks checked against
independent computations, window stitching, padding, metrics and the loss."""

import ast
import json
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from dynamic_stereo import CheckpointError, DynamicStereo, infer_video, load_model, plan_windows, save_checkpoint
from dynamic_stereo.inference import pad_amounts
from dynamic_stereo.losses import sequence_loss, sequence_weights
from dynamic_stereo.metrics import pooled_metrics, report, sequence_errors
from dynamic_stereo.model.attention import TimeAttention, linear_attention
from dynamic_stereo.model.correlation import CorrelationPyramid1D
from dynamic_stereo.model.dynamic_stereo import convex_upsample

# The released state_dict's keys and shapes (a copy of shared/reference/dynamic_stereo_state_dict.json,
# so a clone tests on its own).
REFERENCE = Path(__file__).parent / "data" / "dynamic_stereo_state_dict.json"


@pytest.fixture(scope="module")
def model() -> DynamicStereo:
    torch.manual_seed(0)
    return DynamicStereo().eval()


def clip(t=2, h=64, w=256, seed=1):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(1, t, 3, h, w, generator=g) * 255, torch.rand(1, t, 3, h, w, generator=g) * 255


def test_state_dict_has_the_released_keys_and_shapes(model):
    reference = json.loads(REFERENCE.read_text())
    own = {k: list(v.shape) for k, v in model.state_dict().items()}
    assert own == reference
    assert sum(p.numel() for p in model.parameters()) == 21_471_984
    assert list(model.buffers()) == []


@pytest.mark.parametrize("form", ["bare", "model", "ddp"])
def test_checkpoints_load_strictly_in_every_form(model, form, tmp_path):
    state = model.state_dict()
    payload = {"bare": state, "model": {"model": state, "optimizer": {}},
               "ddp": {"module." + k: v for k, v in state.items()}}[form]
    torch.save(payload, tmp_path / "ckpt.pth")
    loaded = load_model(tmp_path / "ckpt.pth")
    assert all(torch.equal(loaded.state_dict()[k], v) for k, v in state.items())


def test_a_checkpoint_of_another_architecture_is_refused_by_name(model, tmp_path):
    state = dict(model.state_dict())
    del state["fnet.conv1.bias"]
    state["update_block04.mask.2.weight"] = torch.zeros(64, 256, 1, 1)
    torch.save(state, tmp_path / "bad.pth")
    with pytest.raises(CheckpointError, match=r"missing \(fnet.conv1.bias\).*another shape \(update_block04.mask.2.weight\)"):
        load_model(tmp_path / "bad.pth")
    with pytest.raises(CheckpointError, match="does not exist"):
        load_model(tmp_path / "none.pth")


def test_a_damaged_checkpoint_is_one_error_naming_the_file(model, tmp_path):
    """Truncated, emptied and overwritten checkpoints, and one holding arbitrary objects, fail
    with the file named (no unpickler traceback), one with NaN weights names them; the
    dynamic_stereo CLI prints it and exits 2."""
    import subprocess
    import sys

    whole = tmp_path / "whole.pth"
    torch.save(model.state_dict(), whole)
    data = whole.read_bytes()
    damaged = {"truncated": data[:5000], "empty": b"", "random": np.random.default_rng(0).bytes(4096)}
    for name, content in damaged.items():
        (tmp_path / f"{name}.pth").write_bytes(content)
    torch.save({"model": Path("weights")}, tmp_path / "foreign.pth")  # not weights: refused by weights_only
    for name in (*damaged, "foreign"):
        with pytest.raises(ValueError, match=rf"{name}\.pth: not a readable PyTorch checkpoint \(.+\); pass a \.pth"):
            load_model(tmp_path / f"{name}.pth")
    state = dict(model.state_dict())
    state["fnet.conv1.bias"] = state["fnet.conv1.bias"].clone().fill_(float("nan"))
    torch.save(state, tmp_path / "nan.pth")
    with pytest.raises(CheckpointError, match=r"NaN or infinite weights in fnet\.conv1\.bias"):
        load_model(tmp_path / "nan.pth")
    result = subprocess.run([sys.executable, "-m", "dynamic_stereo.cli", "eval", str(tmp_path), "--checkpoint",
                             str(tmp_path / "truncated.pth")], capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "truncated.pth: not a readable PyTorch checkpoint" in result.stderr
    assert "Traceback" not in result.stderr


def test_save_checkpoint_round_trip(model, tmp_path):
    save_checkpoint(tmp_path / "ours.pth", model, step=3)
    assert torch.load(tmp_path / "ours.pth", weights_only=True)["step"] == 3
    loaded = load_model(tmp_path / "ours.pth")
    left, right = clip()
    with torch.no_grad():
        assert torch.equal(loaded(left, right, iters=2, test_mode=True), model(left, right, iters=2, test_mode=True))


@pytest.mark.parametrize("iters", [2, 3])
def test_output_shapes_in_train_and_test_mode(model, iters):
    left, right = clip(t=2)
    with torch.no_grad():
        test = model(left, right, iters=iters, test_mode=True)
        train = model(left, right, iters=iters)
    assert test.shape == (2, 1, 1, 64, 256)
    assert train.shape == (2 * (iters // 2) + iters, 2, 1, 1, 64, 256)
    assert torch.equal(train[-1], test)


def test_bad_input_sizes_are_refused(model):
    with pytest.raises(ValueError, match="at least 256"):
        model(*clip(w=128), iters=2)
    with pytest.raises(ValueError, match="multiples of 16"):
        model(*clip(h=72), iters=2)
    with pytest.raises(ValueError, match="iters"):
        model(*clip(), iters=1)


def test_time_attention_qkv_is_unused(model):
    left, right = clip()
    with torch.no_grad():
        before = model(left, right, iters=2, test_mode=True)
        changed = DynamicStereo().eval()
        changed.load_state_dict(model.state_dict())
        for name, p in changed.named_parameters():
            if name.endswith("temporal_attn.qkv.weight"):
                p.normal_()
        assert torch.equal(changed(left, right, iters=2, test_mode=True), before)


def test_time_embedding_is_resized_by_nearest_neighbour(model):
    embed = torch.arange(5.0)[None, :, None].repeat(1, 1, 256)
    with torch.no_grad():
        model.time_embed.copy_(embed)
        for t in (1, 3, 7, 12):
            rows = model._time_embedding(t)[0, :, 0]
            assert rows.tolist() == [float(np.floor(i * 5 / t)) for i in range(t)]
        model.time_embed.zero_()


def test_carry_over_between_stages_flips_sign():
    """With every flow head silent except a constant step at 1/16, the stages' estimates are
    known: +16 k c at the end of 1/16, its negative through 1/8, positive again at 1/4."""
    torch.manual_seed(0)
    m = DynamicStereo().eval()
    step = 0.25
    with torch.no_grad():
        for block in (m.update_block16, m.update_block08, m.update_block04):
            block.flow_head.conv2.weight.zero_()
            block.flow_head.conv2.bias.zero_()
        m.update_block16.flow_head.conv2.bias.copy_(torch.tensor([step, 0.0]))
        iters = 4
        preds = m(*clip(t=1, h=128), iters=iters)[:, 0, 0, 0]
    centre = preds[:, 40:88, 64:192]
    k = iters // 2
    expected = 16 * k * step
    assert torch.allclose(centre[k - 1], torch.tensor(expected), atol=1e-4)
    assert torch.allclose(centre[k:2 * k], torch.tensor(-expected), atol=1e-4)
    assert torch.allclose(centre[2 * k:], torch.tensor(expected), atol=1e-4)


def test_correlation_lookup_against_dot_products():
    g = torch.Generator().manual_seed(0)
    f1, f2 = torch.randn(1, 8, 2, 40, generator=g), torch.randn(1, 8, 2, 40, generator=g)
    corr = CorrelationPyramid1D(f1, f2, levels=2, radius=2)
    flow = torch.zeros(1, 2, 2, 40)
    flow[0, 0, 1, 10] = 3.25
    flow[0, 1] = 7.0  # the y-component never moves the lookup
    out = corr(flow)
    assert out.shape == (1, 10, 2, 40)

    def level0(y, x2, x1=10):
        return float(f1[0, :, y, x1] @ f2[0, :, y, x2]) / np.sqrt(8) if 0 <= x2 < 40 else 0.0

    pooled = F.avg_pool1d((torch.einsum("cx,cy->xy", f1[0, :, 1], f2[0, :, 1]) / np.sqrt(8))[None], 2, 2)[0]
    for i, d in enumerate(range(-2, 3)):
        x = 10 + 3.25 + d
        lo = int(np.floor(x))
        expected = (1 - (x - lo)) * level0(1, lo) + (x - lo) * level0(1, lo + 1)
        assert out[0, i, 1, 10].item() == pytest.approx(expected, abs=1e-5)
        xl = (10 + 3.25) / 2 + d
        lo = int(np.floor(xl))
        expected = (1 - (xl - lo)) * pooled[10, lo] + (xl - lo) * pooled[10, lo + 1]
        assert out[0, 5 + i, 1, 10].item() == pytest.approx(float(expected), abs=1e-5)
    assert out[0, 2, 0, 0].item() == pytest.approx(level0(0, 0, x1=0), abs=1e-5)
    assert out[0, 0, 0, 0].item() == 0.0  # two pixels left of the row's start
    with pytest.raises(ValueError, match="too narrow"):
        CorrelationPyramid1D(f1[..., :8], f2[..., :8], levels=4)


def test_linear_attention_against_its_formula():
    g = torch.Generator().manual_seed(0)
    q, k, v = (torch.randn(2, n, 3, 4, generator=g) for n in (5, 7, 7))
    phi = lambda x: F.elu(x) + 1  # noqa: E731
    scores = torch.einsum("nlhd,nshd->nlsh", phi(q), phi(k))
    expected = torch.einsum("nlsh,nshd->nlhd", scores / scores.sum(dim=2, keepdim=True), v)
    assert torch.allclose(linear_attention(q, k, v), expected, atol=1e-5)


def test_fresh_time_attention_is_the_identity():
    x = torch.randn(6, 256, 2, 3)
    assert torch.equal(TimeAttention()(x, n_frames=3), x)


def test_convex_upsampling():
    g = torch.Generator().manual_seed(0)
    flow = torch.randn(1, 2, 3, 4, generator=g)
    centre = torch.full((1, 9, 4, 4, 3, 4), -1e4)
    centre[:, 4] = 0
    nearest = convex_upsample(flow, centre.view(1, 144, 3, 4))
    assert torch.allclose(nearest, 4 * flow.repeat_interleave(4, 2).repeat_interleave(4, 3))
    uniform = convex_upsample(flow, torch.zeros(1, 144, 3, 4))
    mean3x3 = 4 * F.avg_pool2d(flow, 3, 1, 1, count_include_pad=True)
    assert torch.allclose(uniform[:, :, 4:8, 4:8], mean3x3[:, :, 1:2, 1:2].expand(1, 2, 4, 4), atol=1e-5)


def released_windows(n, window):
    """The released evaluator's loop, transcribed: which frames each window keeps."""
    stride, kept = window // 2, []
    for i in range(0, n, stride):
        length = min(window, n - i)
        if kept and length >= stride:
            kept += list(range(i + stride // 2, i + (length if length < window else length - stride // 2)))
        elif not kept:
            kept += list(range(i, i + length - stride // 2))
    return kept


@pytest.mark.parametrize("window", [4, 8, 20])
def test_windows_cover_every_frame_exactly_once(window):
    for n in range(1, 46):
        plan = plan_windows(n, window)
        assert [f for w in plan for f in w.kept] == list(range(n)), n
        assert all(w.stop - w.start <= window for w in plan)
        if n >= window:  # as released
            assert [f for w in plan for f in w.kept] == released_windows(n, window)
    assert released_windows(12, 20) == list(range(7))  # what the released code loses
    with pytest.raises(ValueError, match="multiple of 4"):
        plan_windows(10, 10)


def test_padding_amounts():
    assert pad_amounts(720, 1280) == (0, 0, 8, 8)
    assert pad_amounts(100, 100) == (78, 78, 14, 14)
    assert pad_amounts(48, 257) == (15, 16, 8, 8)


def test_infer_video_pads_stitches_and_keeps_every_frame(model):
    left, right = clip(t=5, h=40, w=100)
    with torch.no_grad():
        disparity = infer_video(model, left[0], right[0], iters=2, window=4)
        assert disparity.shape == (5, 40, 100) and (disparity >= 0).all()
        # frames 0-2 come from the first window, 3-4 from the window starting at 2
        padded = [F.pad(x[0, 0:4], (78, 78, 12, 12), mode="replicate")[None] for x in (left, right)]
        first = model(*padded, iters=2, test_mode=True)[:, 0, 0, 12:52, 78:178].abs()
        assert torch.allclose(disparity[:3], first[:3], atol=1e-4)


def test_metrics_on_hand_made_cases():
    gt = np.full((2, 2, 2), 10.0)
    pred = gt.copy()
    pred[0, 0, 0] = 11.5             # one pixel 1.5 px off in frame 0
    valid = np.ones_like(gt, bool)
    valid[1, 1, 1] = False           # and one pixel not valid in frame 1
    r = sequence_errors("a", pred, gt, valid)
    std, rel = r.metrics(), r.metrics(released=True)
    assert std["epe"] == pytest.approx(1.5 / 7) and std["epe_bad_1px"] == pytest.approx(100 / 7)
    assert std["epe_bad_2px"] == 0.0
    # temporal: pixel (0,0) changes by 1.5 against 0; (1,1) is invalid in frame 1
    assert std["tepe"] == pytest.approx(1.5 / 3) and std["tepe_bad_1px"] == pytest.approx(100 / 3)
    assert rel["epe"] == pytest.approx(1.5) and rel["epe_bad_0.5px"] == pytest.approx(100.0)
    out_of_range = sequence_errors("b", np.zeros((1, 1, 2)), np.array([[[600.0, 0.0]]]))
    assert out_of_range.spatial.valid == 0  # gt >= 512 and gt == 0 do not count


def test_pooling_standard_and_released():
    a = sequence_errors("a", np.full((1, 1, 4), 2.0), np.full((1, 1, 4), 1.0))    # 4 px, error 1
    b = sequence_errors("b", np.full((3, 1, 1), 4.0), np.full((3, 1, 1), 1.0))    # 3 frames of 1 px, error 3
    assert pooled_metrics([a, b])["epe"] == pytest.approx((4 * 1 + 3 * 3) / 7)
    assert pooled_metrics([a, b], released=True)["epe"] == pytest.approx((1 * 1 + 3 * 3) / 4)
    assert set(report([a, b])["sequences"]) == {"a", "b"}


def test_sequence_loss_weights_and_mask():
    assert sequence_weights(3) == pytest.approx([0.9 ** 15, 0.9 ** 7.5, 1.0])
    disparity = torch.full((1, 2, 1, 2, 2), 5.0)
    disparity[0, 1, 0, 0, 0] = 800.0                 # beyond 700: ignored
    valid = torch.ones_like(disparity)
    valid[0, 0, 0, 1, 1] = 0                          # invalid: ignored
    predictions = torch.full((3, 2, 1, 1, 2, 2), -4.0)  # negative disparity, 1 px off
    loss, metrics = sequence_loss(predictions, disparity, valid)
    assert loss.item() == pytest.approx(sum(sequence_weights(3)))
    assert metrics["epe"] == pytest.approx(1.0)


def test_the_model_needs_no_blender_and_the_renderer_no_model():
    import subprocess
    import sys
    code = "import sys, dynamic_stereo, dynamic_stereo.cli; assert 'bpy' not in sys.modules, 'bpy was imported'"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
    code = "import sys, dr_render.cli, dr_render.pipeline; assert 'torch' not in sys.modules, 'torch was imported'"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)
    renderer = Path(__file__).resolve().parents[1] / "dr_render"
    for path in renderer.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            assert not any(n.split(".")[0] == "dynamic_stereo" for n in names), f"{path} imports the model"
