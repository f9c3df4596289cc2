"""The human rating page in a real headless Chromium (Debian's chromium + chromedriver, driven by
Selenium): a rater names themself, sees each sequence's four frames without its run or success
label, scores it, and the scores land in SQLite; bad posts are refused."""

from __future__ import annotations

import io
import os
import shutil
import threading
import urllib.error
import urllib.parse
import urllib.request

import pytest
from PIL import Image

from unibyd.score.page import make_server
from unibyd.score.ratings import RatingError, RatingStore, item_id

CHROMIUM, DRIVER = shutil.which("chromium") or shutil.which("chromium-browser"), shutil.which("chromedriver")


def _png(colour: tuple[int, int, int]) -> bytes:
    buf = io.BytesIO()
    Image.new("RGB", (64, 48), colour).save(buf, format="PNG")
    return buf.getvalue()


LABELS = ["runs/unibyd_seed0::lift/panda::epoch550 SUCCESS", "runs/base_seed0::lift/panda::epoch250 FAILED"]


@pytest.fixture()
def site(tmp_path):
    store = RatingStore(tmp_path / "ratings.sqlite")
    for k, label in enumerate(LABELS):
        store.add_item(label, [_png((60 * k + 20 * i, 90, 200 - 40 * i)) for i in range(4)])
    server = make_server(store, port=0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield store, f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()


@pytest.fixture()
def browser(tmp_path):
    if CHROMIUM is None or DRIVER is None:
        why = "needs Chromium and ChromeDriver (Debian: apt-get install chromium chromium-driver)"
        if os.environ.get("UNIBYD_REQUIRE_BROWSER"):
            pytest.fail(why)
        pytest.skip(why)
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 f"--user-data-dir={tmp_path / 'chrome'}"):  # fmt: skip
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    yield driver
    driver.quit()


def _submit(browser, button_id: str) -> None:
    """Click a submit button and wait until the next page has replaced this one: a mark set on this
    page's `window` is gone and the new document has loaded. (Waiting for an element of this page to
    go stale raced the navigation in CI: chromedriver answered "Node with given id does not belong to
    the document" instead of a stale element.)"""
    from selenium.common.exceptions import WebDriverException
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    browser.execute_script("window.__unibydOldPage = true")
    browser.find_element(By.ID, button_id).click()

    def replaced(b) -> bool:
        try:
            return bool(b.execute_script("return !window.__unibydOldPage && document.readyState === 'complete'"))
        except WebDriverException:  # mid-navigation
            return False

    WebDriverWait(browser, 60).until(replaced)


def test_a_rater_scores_every_sequence_blind(site, browser) -> None:
    from selenium.webdriver.common.by import By

    store, url = site
    browser.get(url + "/")
    browser.find_element(By.ID, "rater").send_keys("alice")
    _submit(browser, "start")
    given = {}
    for n, score in enumerate((7, 4)):
        assert browser.find_element(By.TAG_NAME, "h1").text == f"Sequence {n + 1} of 2"
        images = browser.find_elements(By.CSS_SELECTOR, ".frames img")
        assert len(images) == 4
        assert all(browser.execute_script("return arguments[0].complete && arguments[0].naturalWidth", i) == 64
                   for i in images)  # fmt: skip
        # the page's HTML from the page itself: chromedriver's `page_source` raced the navigation
        # once in CI ("Node with given id does not belong to the document")
        page = browser.execute_script("return document.documentElement.outerHTML")
        assert "SUCCESS" not in page and "FAILED" not in page and "unibyd_seed0" not in page  # blind
        assert "[EVALUATION FOCUS]" in page and "9-10: The manipulation is excellently adapted" in page
        item = browser.find_element(By.NAME, "item").get_attribute("value")
        given[item] = float(score)
        browser.find_element(By.ID, f"score{score}").click()
        _submit(browser, "submit")
    assert browser.find_element(By.ID, "done").text == "Thank you, alice"
    assert set(given) == {item_id(label) for label in LABELS}
    assert {i: store.scores(i) for i in given} == {i: [s] for i, s in given.items()}
    exported = {r["label"]: r["score"] for r in store.export()}
    assert exported == {label: given[item_id(label)] for label in LABELS}
    assert "rater" in store.export_text("csv").splitlines()[0]


def test_bad_ratings_are_refused(site) -> None:
    store, url = site
    item = store.items()[0]
    for form in ({"rater": "bob", "item": item, "score": "11"}, {"rater": "", "item": item, "score": "5"},
                 {"rater": "bob", "item": "nope", "score": "5"}, {"rater": "bob", "item": item, "score": "x"}):  # fmt: skip
        req = urllib.request.Request(url + "/rate", data=urllib.parse.urlencode(form).encode(), method="POST")
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(req)
        assert err.value.code == 400
    assert store.scores(item) == []
    with pytest.raises(RatingError, match="PNG"):
        store.add_item("x", [b"GIF89a"])


def test_each_rater_rates_each_item_once_in_an_order_of_their_own(tmp_path) -> None:
    store = RatingStore(tmp_path / "r.sqlite")
    items = [store.add_item(f"run{k}", [_png((k, k, k))]) for k in range(6)]
    orders = {r: store.pending(r) for r in ("ann", "ben", "cal")}
    assert all(sorted(o) == sorted(items) for o in orders.values())
    assert len({tuple(o) for o in orders.values()}) > 1  # not one order for everybody
    store.rate(orders["ann"][0], "ann", 3)
    store.rate(orders["ann"][0], "ann", 5)  # a second score replaces the first
    assert store.scores(orders["ann"][0]) == [5.0] and orders["ann"][0] not in store.pending("ann")
