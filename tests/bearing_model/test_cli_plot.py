"""``--plot`` of ``vfs simulate`` and ``vfs analyze`` (issue 30 item 1): the figure is written
in the format of its suffix, beside the results; a bad suffix is refused before anything runs;
the figure is one of the command's outputs (never an input)."""

from __future__ import annotations

import json
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import pytest

from bearing_model.cli import main as vfs

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "examples" / "data"
MAGIC = {".png": b"\x89PNG\r\n\x1a\n", ".svg": b"<?xml", ".pdf": b"%PDF",
         ".html": b"<!DOCTYPE html>"}


@pytest.mark.parametrize("suffix", [".png", ".svg", ".html"])
def test_simulate_plot(tmp_path, suffix, capsys) -> None:
    fig = tmp_path / f"loop{suffix}"
    rc = vfs(["simulate", "--bearing", "table2.5-group2-ptv", "--history",
              str(DATA / "history.csv"), "--vertical-load", "7.85e5", "--out",
              str(tmp_path / "o.csv"), "--plot", str(fig)])
    assert rc == 0
    assert fig.read_bytes().startswith(MAGIC[suffix])
    assert f"wrote {fig} (figure: hysteresis loop, mu(t), N(t))" in capsys.readouterr().err
    if suffix in (".svg", ".html"):  # the panels of the figure, with their units
        text = fig.read_text()
        for title in ("Hysteresis loop", "Mobilised friction", "surface temperature"):
            assert title in text


def test_analyze_plot_of_a_building(tmp_path) -> None:
    st = {"n_bearings": 4, "base_mass": 8e4,
          "floors": [{"mass": 8e4, "stiffness": 3e8, "height": 3.0},
                     {"mass": 8e4, "stiffness": 2e8, "height": 3.0}],
          "damping": {"type": "rayleigh", "ratio": 0.02, "modes": [1, 2]}}
    (tmp_path / "st.json").write_text(json.dumps(st))
    fig = tmp_path / "a.pdf"
    rc = vfs(["analyze", "--bearing", str(DATA / "bearing.json"), "--structure",
              str(tmp_path / "st.json"), "--ground-motion", str(DATA / "ground-motion.csv"),
              "--out", str(tmp_path / "a.csv"), "--plot", str(fig), "--no-progress"])
    assert rc == 0 and fig.read_bytes().startswith(MAGIC[".pdf"])


class _Page(HTMLParser):
    """The elements of a page, and every URL it would fetch."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[str] = []
        self.fetched: list[str] = []
        self.attrs: dict[str, dict[str, str | None]] = {}

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append(tag)
        self.attrs.setdefault(tag, dict(attrs))
        for k, v in attrs:
            if k in ("src", "href", "xlink:href") and v and not v.startswith("#"):
                self.fetched.append(v)


def _simulate_page(tmp_path: Path) -> Path:
    page = tmp_path / "loop.html"
    assert vfs(["simulate", "--bearing", "table2.5-group2-ptv", "--history",
                str(DATA / "history.csv"), "--vertical-load", "7.85e5", "--out",
                str(tmp_path / "o.csv"), "--plot", str(page)]) == 0
    return page


def test_the_html_figure_is_one_self_contained_page(tmp_path) -> None:
    """One page: the figure's SVG inline (scaled by its viewBox), titled and captioned by its
    panels, no script, nothing fetched."""
    text = _simulate_page(tmp_path).read_text(encoding="utf-8")
    page = _Page()
    page.feed(text)
    assert page.tags[:2] == ["html", "head"] and page.tags.count("svg") == 1
    assert "script" not in page.tags and "iframe" not in page.tags and page.fetched == []
    assert "viewbox" in page.attrs["svg"]
    label = page.attrs["figure"]["aria-label"] or ""
    for title in ("Hysteresis loop", "Mobilised friction", "Normal force"):
        assert title in label
    assert "<?xml" not in text and "<!DOCTYPE svg" not in text


def test_the_html_figure_draws_in_a_browser(tmp_path) -> None:
    """Headless Chromium renders the page from the file alone (no network): the figure's
    lines are drawn (a share of the screenshot is neither white nor near it)."""
    exe = shutil.which("chromium")
    if exe is None:
        pytest.skip("chromium not installed (Debian's chromium renders the page)")
    page = _simulate_page(tmp_path)
    shot = tmp_path / "shot.png"
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu",
                        "--disable-background-networking", "--no-first-run",
                        f"--user-data-dir={profile}", "--window-size=1000,900",
                        f"--screenshot={shot}", page.as_uri()],
                       capture_output=True, timeout=120, check=False)
    assert shot.exists(), "chromium wrote no screenshot"
    import matplotlib.image

    rgb = matplotlib.image.imread(shot)[..., :3]
    inked = (rgb.min(axis=-1) < 0.6).mean()  # lines, text, ticks
    colour = (rgb.max(axis=-1) - rgb.min(axis=-1) > 0.3).mean()  # the coloured traces
    assert inked > 0.01 and colour > 0.002, (inked, colour)


def test_a_plot_suffix_that_is_no_figure_format_is_refused_first(tmp_path, capsys) -> None:
    out = tmp_path / "o.csv"
    rc = vfs(["simulate", "--bearing", "table2.5-group2", "--history",
              str(DATA / "history.csv"), "--vertical-load", "7.85e5", "--out", str(out),
              "--plot", str(tmp_path / "f.jpg")])
    assert rc == 2 and not out.exists() and not (tmp_path / "f.jpg").exists()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--plot" in err and ".png, .svg, .pdf" in err


def test_the_plot_may_not_be_an_input(tmp_path, capsys) -> None:
    hist = tmp_path / "h.png"  # a history CSV named like a figure
    hist.write_bytes((DATA / "history.csv").read_bytes())
    rc = vfs(["simulate", "--bearing", "table2.5-group2", "--history", str(hist),
              "--vertical-load", "7.85e5", "--out", str(tmp_path / "o.csv"), "--plot",
              str(hist)])
    assert rc == 2 and hist.read_bytes() == (DATA / "history.csv").read_bytes()
    assert "refusing to overwrite an input" in capsys.readouterr().err
