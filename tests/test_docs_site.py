"""The built documentation reads offline: no page loads anything from another host, and the theory page's
equations are typeset by the bundled MathJax in headless Chromium with the network off.

``make docs`` builds the site and runs this file against it (``SPACEMANIP_DOCS_SITE``, the built site's
folder); without that variable the tests are skipped, since building the site runs the gallery (minutes).
Chromium is Debian's (``.ci/run`` installs it); without it the browser test is skipped, unless
``SPACEMANIP_REQUIRE_BROWSER=1`` (``make docs`` sets it) makes that a failure.  The browser runs in a network
namespace of its own with only a loopback (``unshare --net``, where the machine allows it) and with a host
resolver that resolves nothing, and its net log lists every request it made: none may leave the machine.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import urlsplit

import pytest

SITE = Path(os.environ["SPACEMANIP_DOCS_SITE"]) if os.environ.get("SPACEMANIP_DOCS_SITE") else None
pytestmark = pytest.mark.skipif(SITE is None, reason="make docs runs this against the site it builds")

# The elements and attributes through which a page loads something (a link loads only for these relations).
LOADING = {
    "script": "src",
    "img": "src",
    "iframe": "src",
    "embed": "src",
    "source": "src",
    "video": "src",
    "audio": "src",
    "object": "data",
}
CSS_FETCH = re.compile(r"(?:@import|url\()\s*['\"]?(?:https?:)?//[^'\")\s]+")
LOADING_LINKS = {"stylesheet", "icon", "preload", "modulepreload", "prefetch", "manifest", "apple-touch-icon"}


def _outside(url: str) -> bool:
    """Whether ``url`` names another host (a scheme with a network location, or a scheme-relative ``//``)."""
    parts = urlsplit(url.strip())
    return bool(parts.netloc) or parts.scheme not in ("", "file", "data", "blob", "about", "javascript", "mailto")


class _Page(HTMLParser):
    """What a page loads, and its text outside scripts and styles."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.loads: list[str] = []
        self.text: list[str] = []
        self._skip = 0

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = {k: v or "" for k, v in attrs}
        if tag in LOADING and a.get(LOADING[tag]):
            self.loads.append(a[LOADING[tag]])
        if tag == "link" and LOADING_LINKS & set(a.get("rel", "").lower().split()) and a.get("href"):
            self.loads.append(a["href"])
        if tag in ("script", "style", "template"):
            self._skip += 1

    def handle_endtag(self, tag: str) -> None:
        if tag in ("script", "style", "template") and self._skip:
            self._skip -= 1

    def handle_data(self, data: str) -> None:
        if not self._skip:
            self.text.append(data)


def _parse(html: str) -> _Page:
    page = _Page()
    page.feed(html)
    return page


def test_the_site_bundles_mathjax_and_no_page_loads_from_another_host():
    pages = sorted(SITE.rglob("*.html"))
    assert len(pages) > 10 and (SITE / "theory" / "index.html") in pages
    assert (SITE / "_static" / "mathjax" / "tex-chtml.js").is_file()
    assert list((SITE / "_static" / "mathjax" / "output" / "chtml" / "fonts" / "woff-v2").glob("*.woff"))
    outside = []
    for page in pages:
        text = page.read_text(encoding="utf-8")
        outside += [f"{page.relative_to(SITE)}: {u}" for u in _parse(text).loads if _outside(u)]
        # Inline styles that fetch: an @import or url() of another host.
        outside += [f"{page.relative_to(SITE)}: {m}" for m in CSS_FETCH.findall(text)]
    for sheet in SITE.rglob("*.css"):
        outside += [f"{sheet.relative_to(SITE)}: {m}" for m in CSS_FETCH.findall(sheet.read_text(encoding="utf-8"))]
    assert outside == []
    theory = (SITE / "theory" / "index.html").read_text(encoding="utf-8")
    assert "_static/mathjax/tex-chtml.js" in theory


def _chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        if os.environ.get("SPACEMANIP_REQUIRE_BROWSER") == "1":
            pytest.fail("chromium is not installed (.ci/run installs Debian's chromium)")
        pytest.skip("no chromium on this machine")
    return exe


def _offline() -> list[str]:
    """The command prefix that runs a program with no network but a loopback, where this machine allows it."""
    unshare = shutil.which("unshare")
    if unshare and subprocess.run([unshare, "--net", "true"], capture_output=True).returncode == 0:
        return [unshare, "--net"]
    return []


# Run in the page once MathJax has typeset it: how many formulas it typeset, the text left as raw TeX, and every
# element of the article that runs past the article's right edge (a long name that does not wrap).
PROBE = """
<script>
window.addEventListener("load", () => {
  const report = (extra) => {
    const article = document.querySelector("article") || document.body;
    const right = article.getBoundingClientRect().right + 1;
    const wide = [...article.querySelectorAll("*")].filter((e) => e.getBoundingClientRect().right > right)
      .filter((e) => !e.closest("mjx-container, .MathJax, mjx-assistive-mml"))
      .map((e) => `${e.tagName.toLowerCase()}: ${(e.textContent || "").trim().slice(0, 60)}`);
    const out = document.createElement("pre");
    out.id = "offline-probe";
    const scripts = [...document.scripts].map((e) => e.src).filter((u) => u);
    const fonts = [...document.fonts].filter((f) => f.status === "loaded").map((f) => f.family);
    const typeset = document.querySelectorAll("mjx-container").length;
    out.textContent = JSON.stringify({typeset, wide, scripts, fonts, ...extra});
    document.body.appendChild(out);
  };
  if (!window.MathJax || !MathJax.startup) { report({error: "MathJax did not load"}); return; }
  MathJax.startup.promise.then(() => report({}), (e) => report({error: String(e)}));
});
</script>
"""


def _open(page: Path, tmp_path: Path) -> tuple[str, list[str]]:
    """Open ``page`` headless with the network off: its DOM once loaded, and the URLs the page asked the network
    for (the net log's requests with the page as initiator; the browser's own, such as its update checks, have
    none and are not the page's)."""
    netlog = tmp_path / f"{page.stem}.netlog.json"
    command = [
        *_offline(),
        _chromium(),
        "--headless",
        "--no-sandbox",
        "--disable-background-networking",
        "--disable-component-update",
        "--no-first-run",
        "--host-resolver-rules=MAP * ~NOTFOUND",  # no name resolves: nothing can be fetched even with a network
        f"--log-net-log={netlog}",
        "--window-size=1280,900",
        "--virtual-time-budget=20000",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--dump-dom",
        page.as_uri(),
    ]
    out = subprocess.run(command, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr[-2000:]
    log = json.loads(netlog.read_text(encoding="utf-8"))
    start = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    asked = [
        e["params"]["url"]
        for e in log["events"]
        if e["type"] == start and "url" in e.get("params", {}) and e["params"].get("initiator") != "not an origin"
    ]
    return out.stdout, asked


def test_the_theory_page_renders_its_equations_in_chromium_with_the_network_off(tmp_path):
    site = tmp_path / "site"
    shutil.copytree(SITE, site)
    theory = site / "theory" / "index.html"
    source = theory.read_text(encoding="utf-8")
    probe = theory.with_name("offline-probe.html")
    probe.write_text(source.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    dom, asked = _open(probe, tmp_path)
    assert asked == [], f"the page asked the network for {asked}"
    found = re.search(r'<pre id="offline-probe"[^>]*>(.*?)</pre>', dom, flags=re.S)
    assert found is not None, f"the probe did not report: {dom[-1500:]}"
    report = json.loads(html.unescape(found.group(1)))
    assert "error" not in report, report
    assert any(u.endswith("/_static/mathjax/tex-chtml.js") for u in report["scripts"]), report["scripts"]
    assert [u for u in report["scripts"] if _outside(u)] == []
    assert any(f.startswith("MJXTEX") for f in report["fonts"]), f"MathJax's fonts did not load: {report['fonts']}"
    equations = source.count('class="math notranslate nohighlight"')
    assert equations >= 10 and report["typeset"] >= equations, (report["typeset"], equations)
    text = "".join(_parse(dom).text)
    raw = [m.start() for m in re.finditer(r"\\[\[\(]", text)]
    assert raw == [], f"raw TeX left in the rendered text: {[text[i : i + 40] for i in raw[:3]]}"
    assert report["wide"] == [], f"past the article's edge: {report['wide'][:5]}"

    # The check sees a page that does load from a CDN: the same page with MathJax's address put back on one.
    cdn = "https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-chtml.js"
    online = theory.with_name("online-probe.html")
    online.write_text(re.sub(r'src="[^"]*_static/mathjax/tex-chtml.js"', f'src="{cdn}"', source), encoding="utf-8")
    dom, asked = _open(online, tmp_path)
    assert asked == [cdn]
    assert re.search(r"\\[\[\(]", "".join(_parse(dom).text)), "without MathJax the TeX stays raw"
