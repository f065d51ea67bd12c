"""Headless Chromium for the view's tests: Debian's `chromium` and `chromedriver`, driven by
Selenium (no browser download; the machine's network is closed, so Chromium's background
services are switched off)."""

import io
import os
import shutil
import time
from pathlib import Path

CHROMIUM = os.environ.get("CHROMIUM_BIN", "/usr/bin/chromium")
CHROMEDRIVER = os.environ.get("CHROMEDRIVER_BIN", "/usr/bin/chromedriver")


def chromium(tmp: Path, width: int = 1280, height: int = 800):
    """A headless Chromium of its own profile in `tmp`."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    for exe in (CHROMIUM, CHROMEDRIVER):
        assert shutil.which(exe), (
            f"{exe} not found: the view's browser tests need Debian's chromium and chromium-driver "
            "(./test.sh installs them with apt-get when it runs as root)"
        )
    o = webdriver.ChromeOptions()
    o.binary_location = CHROMIUM
    for a in (
        "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--disable-dev-shm-usage", "--force-device-scale-factor=1", f"--window-size={width},{height}",
        f"--user-data-dir={tmp / 'chromium-profile'}",
    ):
        o.add_argument(a)
    d = webdriver.Chrome(service=Service(CHROMEDRIVER), options=o)
    d.set_page_load_timeout(20)
    d.set_script_timeout(10)
    return d


def wait_for(driver, script, timeout, what):
    """Polls `script` (JavaScript returning a value) until it is truthy."""
    deadline = time.time() + timeout
    last = None
    while time.time() < deadline:
        last = driver.execute_script(script)
        if last:
            return last
        time.sleep(0.1)
    raise AssertionError(f"{what} within {timeout} s (last: {last!r})")


def screenshot(driver):
    """The window as a PIL image."""
    from PIL import Image

    return Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB")


def changed_near(a, b, x, y, r=14, threshold=40):
    """Pixels whose difference's luminance exceeds `threshold` within `r` px of (x, y)."""
    from PIL import ImageChops

    box = (max(0, int(x - r)), max(0, int(y - r)), int(x + r), int(y + r))
    diff = ImageChops.difference(a.crop(box), b.crop(box)).convert("L")
    return diff.point(lambda p: 255 if p > threshold else 0).histogram()[255]


def keep(image, name):
    """Saves `image` as `name` in $VIEW_SCREENSHOTS (the README's pictures), if set."""
    out = os.environ.get("VIEW_SCREENSHOTS")
    if out:
        Path(out).mkdir(parents=True, exist_ok=True)
        image.save(Path(out) / name, optimize=True)
