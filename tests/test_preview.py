"""Preview videos and the dataset browser (issue 27): the CLI writes a preview after every
render, it decodes to one grid per frame with the images where the grid says, the colour
encodings mean what their legends say, and the static site opens in a real headless browser
with its video loaded and every link resolving."""

import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote

import cv2
import numpy as np
import pytest

from dr_render.cli import main
from dr_render.preview import TILE_WIDTH, PreviewGrid
from dr_render.visualize import flow_colours, id_colours

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _decode(path: Path) -> list[np.ndarray]:
    capture, frames = cv2.VideoCapture(str(path)), []
    while True:
        ok, frame = capture.read()
        if not ok:
            return frames
        frames.append(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float(10 * np.log10(255.0 ** 2 / max(mse, 1e-12)))


def test_flow_colours_follow_the_middlebury_wheel():
    """No motion is white; rightwards red, leftwards cyan, downwards yellow, upwards
    blue-violet (the wheel's order); colour grows with length and darkens past the scale."""
    flows = np.array([[[0, 0], [4, 0], [-4, 0], [0, 4], [0, -4], [2, 0], [8, 0]]], np.float32)
    zero, right, left, down, up, half, over = flow_colours(flows, 4.0)[0].astype(int)
    assert list(zero) == [255, 255, 255]
    assert right[0] == 255 and right[1] < 10 and right[2] < 60
    assert left[0] < 10 and left[1] > 200 and left[2] == 255
    assert down[0] == 255 and down[1] > 150 and down[2] < 10
    assert up[2] > 200 and up[1] < 10 and 60 < up[0] < 255
    assert half.min() > right.min() and half[0] == 255  # half the scale: paler
    assert over.max() <= 0.75 * 255 + 1  # beyond the scale: darkened
    ids = id_colours(np.array([[0, 1, 2, 3]], np.uint16))[0]
    assert list(ids[0]) == [0, 0, 0] and len({tuple(c) for c in ids[1:]}) == 3


def test_every_render_writes_a_preview_that_decodes_to_the_grid(cli_sequence, tmp_path):
    """The CLI's render left ``preview.webm``: one frame per sequence frame, the 3x3 grid's size,
    its first tiles the left and right images of that frame (after the lossy encoding 37-38 dB;
    the other view reads 18 dB, the next frame 26-30)."""
    video = cli_sequence.root / "preview.webm"
    assert video.is_file(), "the render wrote no preview"
    frames = _decode(video)
    grid = PreviewGrid(cli_sequence)
    expected = grid.frame(0)
    assert len(frames) == cli_sequence.n_frames
    assert frames[0].shape == expected.shape
    tile_w, tile_h = grid.tile
    assert expected.shape[1] == 3 * tile_w and TILE_WIDTH[0] <= tile_w <= TILE_WIDTH[1]
    header = expected.shape[0] - 3 * tile_h
    for k in (0, cli_sequence.n_frames - 1):
        left = cv2.resize(cli_sequence.load("left", "rgb_png", k), grid.tile, interpolation=cv2.INTER_NEAREST)
        tile = frames[k][header + 40:header + tile_h, :tile_w]  # below the tile's title
        assert _psnr(tile, left[40:]) > 33, f"frame {k}: the left tile is not the left image"
        right = cv2.resize(cli_sequence.load("right", "rgb_png", k), grid.tile, interpolation=cv2.INTER_NEAREST)
        assert _psnr(frames[k][header + 40:header + tile_h, tile_w:2 * tile_w], right[40:]) > 33


def test_preview_command_writes_other_containers_and_refuses_unknown_ones(cli_sequence, tmp_path, capsys):
    out = tmp_path / "grid.mp4"
    assert main(["preview", str(cli_sequence.root), "--out", str(out)]) == 0
    assert len(_decode(out)) == cli_sequence.n_frames
    assert main(["preview", str(cli_sequence.root), "--out", str(tmp_path / "grid.gif")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ".gif" in err[0] and ".webm" in err[0]
    assert not (tmp_path / "grid.gif").exists()


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links = []

    def handle_starttag(self, tag, attrs):
        self.links += [v for k, v in attrs if k in ("href", "src") and v]


def _chromium(*args: str) -> str:
    result = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--mute-audio",
                             "--autoplay-policy=no-user-gesture-required", *args],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout


def test_the_site_opens_in_a_browser_with_its_video_loaded_and_links_resolving(cli_sequence, tmp_path):
    """A batch-like folder (two splits, one sequence validated, one without a preview of its
    own): the index lists both with their validation state, every href and src of every page
    exists on disk, and headless Chromium renders the index and plays a sequence page's video
    (the page marks the video element once its first frame has loaded)."""
    if CHROMIUM is None:
        pytest.fail("chromium is missing: `bash install.sh --test` installs Debian's chromium")
    root = tmp_path / "dataset"
    for split in ("train", "valid"):
        shutil.copytree(cli_sequence.root, root / split / "seq_a")
        (root / split / "seq_a" / "validation.json").unlink(missing_ok=True)  # another test's run
    (root / "valid" / "seq_a" / "preview.webm").unlink()
    assert main(["validate", str(root / "train" / "seq_a")]) == 0
    assert main(["browse", str(root)]) == 0
    site = root / "site"
    index = (site / "index.html").read_text()
    assert "train/seq_a" in index and "valid/seq_a" in index
    assert re.search(r"class='ok'>\d+ passed", index) and "not validated" in index
    assert (site / "videos" / "valid__seq_a.webm").is_file()  # written into the site, not the data
    assert not (root / "valid" / "seq_a" / "preview.webm").exists()
    pages = [site / "index.html", *sorted((site / "sequences").glob("*.html"))]
    assert len(pages) == 3
    for page in pages:
        parser = _Links()
        parser.feed(page.read_text())
        assert parser.links, f"{page.name} links to nothing"
        for link in parser.links:
            target = (page.parent / unquote(link.split("#")[0])).resolve()
            assert target.exists(), f"{page.name}: {link} does not resolve"
    shot = tmp_path / "index.png"
    _chromium("--window-size=1200,800", f"--screenshot={shot}", (site / "index.html").as_uri())
    image = cv2.imread(str(shot))
    assert image is not None and image.shape[:2] == (800, 1200) and image.std() > 10
    for page in pages[1:]:
        dom = _chromium("--virtual-time-budget=10000", "--dump-dom", page.as_uri())
        video = re.search(r"<video[^>]*>", dom)
        assert video and 'data-loaded="1"' in video.group(0), f"{page.name}: the video did not load"
        assert "Assets and licences" in dom and "CC0-1.0" in dom
        assert ("<h2>Validation</h2>" in dom) == page.name.startswith("train__")
