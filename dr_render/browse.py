"""A static HTML site for rendered sequences: an index of every sequence below a folder (with a
thumbnail, scene, seed, split, baseline, actors and validation result) and a page per sequence
(its preview video, top-down plan, validation table, metadata and assets with their licences).

Plain HTML with a little JavaScript (a filter on the index, a mark once a video has loaded), no
framework and no server: the pages open from disk and link to the sequences' own files by
relative paths, so the site stays valid while it sits beside the data."""

from __future__ import annotations

import html
import json
import os
from pathlib import Path

import cv2

from .errors import DrRenderError
from .preview import DEFAULT_NAME as PREVIEW_NAME, write_preview
from .io.sequence import Sequence, find_sequences
from .io.files import atomic_write, save_png

STYLE = """body{font-family:sans-serif;margin:1.5em;color:#222}table{border-collapse:collapse}
td,th{border:1px solid #ccc;padding:4px 8px;text-align:left;vertical-align:top}th{background:#eee}
img.thumb{width:160px}.ok{color:#080}.fail{color:#c00;font-weight:bold}.none{color:#888}
pre{background:#f6f6f6;padding:8px;max-height:30em;overflow:auto}video,img.plan{max-width:100%}"""
FILTER_JS = """function filterRows(text){text=text.toLowerCase();for(const row of document.querySelectorAll(
'tbody tr')){row.style.display=row.textContent.toLowerCase().includes(text)?'':'none';}}"""
VIDEO_JS = """const v=document.querySelector('video');v.addEventListener('loadeddata',()=>{
v.dataset.loaded='1';document.title+=' [video loaded]';});if(v.readyState>=2){v.dataset.loaded='1';}"""


def _page(title: str, body: str, script: str = "") -> str:
    return (f"<!DOCTYPE html>\n<html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{STYLE}</style></head><body>\n{body}\n<script>{script}</script></body></html>\n")


def _write_text(path: Path, text: str) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(text))


def _link(target: Path, page_dir: Path) -> str:
    """A relative URL from a page in ``page_dir`` to ``target`` (quoted for an attribute)."""
    return html.escape(Path(os.path.relpath(target.resolve(), page_dir.resolve())).as_posix(), quote=True)


def _validation(seq: Path, root: Path) -> list[dict] | None:
    """This sequence's checks from the nearest ``validation.json`` (its own, then its folders' up
    to ``root``), or None where it was never validated."""
    folder = seq
    while True:
        report = folder / "validation.json"
        if report.is_file():
            try:
                results = [r for r in json.loads(report.read_text()).get("results", []) if r.get("sequence") == seq.name]
            except (json.JSONDecodeError, OSError, AttributeError):
                results = []
            if results:
                return results
        if folder == root or folder.parent == folder:
            return None
        folder = folder.parent


def _manifest(root: Path) -> dict:
    path = root / "manifest.json"
    try:
        data = json.loads(path.read_text()) if path.is_file() else {}
    except (json.JSONDecodeError, OSError):
        return {}
    return data if isinstance(data, dict) else {}


def _summary(checks: list[dict] | None, entry: dict) -> tuple[str, str]:
    """(css class, text) of the validation result: from validate's report, else the batch manifest."""
    if checks is not None:
        failed = [c for c in checks if not c.get("passed")]
        return ("fail", f"{len(failed)} of {len(checks)} failed") if failed else ("ok", f"{len(checks)} passed")
    if "validated" in entry:
        failures = entry.get("validation_failures") or []
        return ("ok", "passed") if entry["validated"] else ("fail", "failed: " + "; ".join(failures))
    return ("none", "not validated")


def _table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{h}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>\n" for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>\n{body}</tbody></table>"


def _sequence_page(seq: Sequence, key: str, site: Path, video: Path | None, checks: list[dict] | None,
                   status: tuple[str, str]) -> str:
    meta, pages = seq.metadata, site / "sequences"
    e = html.escape
    parts = [f"<p><a href='../index.html'>&larr; all sequences</a></p><h1>{e(key)}</h1>",
             f"<p>{e(str(meta.get('scene')))}, seed {e(str(meta.get('seed')))}, {seq.n_frames} frames at "
             f"{meta.get('width')}x{meta.get('height')}, {float(meta.get('fps', 30)):g} fps, baseline "
             f"{float(meta.get('baseline_m', 0)) * 100:.1f} cm. Validation: <span class='{status[0]}'>"
             f"{e(status[1])}</span></p>",
             f"<h2>Preview</h2><video controls loop muted autoplay src='{_link(video, pages)}'></video>" if video
             else "<h2>Preview</h2><p class='none'>no frame rendered yet</p>",
             "<p>Rows: left and right RGB, disparity; forward flow (colour wheel), instance ids, foreground mask; "
             "occlusions (right view, t+1, t-1).</p>"]
    if seq.layout.topdown_path.is_file():
        parts.append(f"<h2>Top-down plan</h2><img class='plan' src='{_link(seq.layout.topdown_path, pages)}' "
                     f"alt='top-down plan'>")
    if checks is not None:
        rows = [[e(c.get("check", "")), e(c.get("metric", "")), e(f"{c.get('value', float('nan')):.4g}"),
                 e(c.get("threshold", "")), "<span class='ok'>ok</span>" if c.get("passed")
                 else f"<span class='fail'>FAIL</span> {e(c.get('detail', ''))}"] for c in checks]
        parts.append("<h2>Validation</h2>" + _table(["check", "metric", "value", "threshold", "result"], rows))
    actors = [r for r in meta.get("instances", []) if r.get("foreground")]
    if actors:
        parts.append("<h2>Actors</h2>" + _table(["instance", "name", "category"], [
            [e(str(r.get("id", ""))), e(str(r.get("name", ""))), e(str(r.get("category", "")))]
            for r in actors]))
    assets = meta.get("assets", [])
    parts.append("<h2>Assets and licences</h2>" + _table(["asset", "source", "licence", "attribution"], [
        [e(str(a.get("name", ""))), e(str(a.get("source", ""))), e(str(a.get("licence", ""))),
         e(str(a.get("attribution", "")))] for a in assets]))
    parts.append(f"<h2>Metadata</h2><p><a href='{_link(seq.layout.metadata_path, pages)}'>metadata.json</a>, "
                 f"<a href='{_link(seq.layout.cameras_path, pages)}'>cameras.json</a></p>"
                 f"<details><summary>show metadata.json</summary><pre>{e(json.dumps(meta, indent=1))}</pre></details>")
    return _page(key, "\n".join(parts), VIDEO_JS)


def build_site(root: str | Path, out: str | Path, sequences: list[Path] | None = None) -> Path:
    """Write the site for ``sequences`` (default: every sequence at or below ``root``) into
    ``out``; the index's path. A sequence without a preview video gets one, written into the
    site (its own folder is left as it is)."""
    root, out = Path(root), Path(out)
    manifest = _manifest(root)
    rows = []
    for seq_dir in find_sequences(root) if sequences is None else sequences:
        seq = Sequence(seq_dir)
        rel = seq_dir.relative_to(root) if seq_dir != root else Path(seq_dir.name)
        key = rel.as_posix()
        slug = key.replace("/", "__")
        entry = manifest.get(key, {})
        split = entry.get("split") or (rel.parts[0] if len(rel.parts) > 1 else "-")
        video: Path | None = seq_dir / PREVIEW_NAME
        if not video.is_file():
            try:
                video, _ = write_preview(seq_dir, out / "videos" / f"{slug}.webm")
            except DrRenderError:  # no frame rendered yet: the page says so
                video = None
        middle = seq.n_frames // 2
        thumb = out / "thumbs" / f"{slug}.png"
        if seq.layout.path("left", "rgb_png", middle).is_file():  # else the row's image is missing
            image = cv2.cvtColor(seq.load("left", "rgb_png", middle), cv2.COLOR_RGB2BGR)
            save_png(thumb, cv2.resize(image, (320, int(round(320 * image.shape[0] / image.shape[1]))),
                                       interpolation=cv2.INTER_AREA))
        checks = _validation(seq_dir, root)
        status = _summary(checks, entry)
        page = out / "sequences" / f"{slug}.html"
        _write_text(page, _sequence_page(seq, key, out, video, checks, status))
        meta = seq.metadata
        actors = [r.get("category", "?") for r in meta.get("instances", []) if r.get("foreground")]
        e = html.escape
        rows.append([f"<a href='sequences/{e(slug)}.html'><img class='thumb' src='thumbs/{e(slug)}.png' alt=''></a>",
                     f"<a href='sequences/{e(slug)}.html'>{e(key)}</a>", e(str(meta.get("scene", ""))),
                     e(str(meta.get("seed", ""))), e(split), f"{float(meta.get('baseline_m', 0)) * 100:.1f} cm",
                     f"{seq.n_frames} at {meta.get('width')}x{meta.get('height')}",
                     e(f"{len(actors)}: {', '.join(actors)}" if actors else "0"),
                     f"<span class='{status[0]}'>{e(status[1])}</span>"])
    body = (f"<h1>{html.escape(root.resolve().name)}: {len(rows)} sequence{'s' if len(rows) != 1 else ''}</h1>"
            "<p><input placeholder='filter (scene, split, category, ...)' oninput='filterRows(this.value)' size=40></p>"
            + _table(["", "sequence", "scene", "seed", "split", "baseline", "frames", "actors", "validation"], rows))
    index = out / "index.html"
    _write_text(index, _page(f"dr-render: {root.name}", body, FILTER_JS))
    return index
