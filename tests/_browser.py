"""Headless Chromium for the report tests: render a page, count the images that decoded."""

import shutil
import subprocess


def chromium():
    """The Chromium executable, or None (the tests that need it skip)."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def images_loaded(html_text, tmp_path):
    """``(decoded, total)`` images of ``html_text`` once rendered by headless Chromium."""
    script = (
        "<script>window.onload=function(){var im=document.images,ok=0;"
        "for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0)ok++;}"
        "document.title='loaded '+ok+' of '+im.length;};</script>"
    )
    page = tmp_path / "probe.html"
    page.write_text(html_text.replace("</body>", script + "</body>"))
    cmd = [
        chromium(),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={tmp_path / 'prof'}",
        "--virtual-time-budget=5000",
        "--dump-dom",
        page.as_uri(),
    ]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=120).stdout
    start = dom.find("<title>loaded ")
    if start < 0:
        return 0, -1
    ok, _, total = dom[start + len("<title>loaded ") : dom.find("</title>", start)].partition(" of ")
    return int(ok), int(total)
