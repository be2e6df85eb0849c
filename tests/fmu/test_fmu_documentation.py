"""quad.fmu carries its documentation: documentation/index.html naming every variable, and a plot."""

from __future__ import annotations

import html
import re
import zipfile

import pytest
from fmpy import read_model_description


@pytest.fixture(scope="module")
def archive(quad_fmu):
    with zipfile.ZipFile(quad_fmu) as z:
        yield z


def test_index_html_mentions_every_variable(archive, quad_fmu):
    assert "documentation/index.html" in archive.namelist()
    text = archive.read("documentation/index.html").decode("utf-8")
    assert text.lstrip().lower().startswith("<!doctype html>") and "</html>" in text
    cells = {html.unescape(c) for c in re.findall(r"<td>([^<]*)</td>", text)}
    names = [v.name for v in read_model_description(str(quad_fmu)).modelVariables]
    missing = [n for n in names if n not in cells]
    assert not missing, f"variables missing from documentation/index.html: {missing}"
    for v in read_model_description(str(quad_fmu)).modelVariables:
        assert html.escape(v.description) in text, f"description of {v.name} missing"


def test_documentation_has_a_png_that_index_html_shows(archive):
    pngs = [n for n in archive.namelist() if n.startswith("documentation/") and n.endswith(".png")]
    assert pngs
    text = archive.read("documentation/index.html").decode("utf-8")
    for name in pngs:
        data = archive.read(name)
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name
        width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
        assert width >= 300 and height >= 150, (name, width, height)
    shown = set(re.findall(r'<img[^>]+src="([^"]+)"', text))
    assert any(f"documentation/{s}" in pngs for s in shown), f"index.html shows none of {pngs}"
