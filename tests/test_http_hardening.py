"""The HTTP side of the classroom issue: offline /docs, plain-text captions, a chunked advance,
4xx (never 500) for text and numbers JSON cannot carry, the Host check on 0.0.0.0 / ::, one
Origin / Host header per request, and one meaning of "reset"."""

from __future__ import annotations

import threading
import time
from urllib.parse import urlsplit

import numpy as np
import pytest
from fastapi.testclient import TestClient

from tests.support import Refs
from wmr_lab.lab import registry
from wmr_lab.lab.runner import LessonRun
from wmr_lab.serve import hosts
from wmr_lab.serve.guard import lone_surrogate_in_json
from wmr_lab.serve.text import caption_markdown, plain_markdown
from wmr_lab.serve.web import create_app

JSON = {"content-type": "application/json"}
BIG_INT = "1" + "0" * 400  # a JSON integer too large for a float (1e400)


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(None)) as c:
        yield c


# --- 1. /docs from local, packaged assets -----------------------------------------------------
def test_docs_html_references_only_same_origin_urls(client: TestClient) -> None:
    r = client.get("/docs")
    assert r.status_code == 200 and "text/html" in r.headers["content-type"]
    html = r.text
    parser = Refs()
    parser.feed(html)
    assert parser.refs, "the docs page links its script, style and icon"
    for ref in parser.refs:
        parts = urlsplit(ref)
        assert not parts.scheme and not parts.netloc, f"/docs references {ref!r} off-origin"
        assert ref.startswith("/"), ref
        assert client.get(ref).status_code == 200, f"{ref} is not served"
    assert "//" not in html.replace("://", "")  # no protocol-relative URL in the inline script
    for outside in ("cdn", "jsdelivr", "unpkg", "googleapis", "gstatic", "tiangolo", "http"):
        assert outside not in html.lower(), f"{outside!r} in the /docs page"
    assert '"validatorUrl": null' in html  # no badge fetched from swagger.io
    assert "url: '/openapi.json'" in html and client.get("/openapi.json").status_code == 200


def test_redoc_redirects_to_the_local_docs(client: TestClient) -> None:
    r = client.get("/redoc", follow_redirects=False)
    assert r.status_code in (302, 307) and r.headers["location"] == "/docs"


def test_docs_assets_are_the_packaged_swagger_ui(client: TestClient) -> None:
    js = client.get("/docs-assets/swagger-ui-bundle.js")
    assert js.status_code == 200 and "SwaggerUIBundle" in js.text
    assert client.get("/docs-assets/swagger-ui.css").status_code == 200


# --- 2. captions are plain text ---------------------------------------------------------------
ATTACK = '<iframe srcdoc="<script>parent.alert(1)</script>"></iframe>'


def _render(md: str) -> str:
    from markdown_it import MarkdownIt

    return MarkdownIt("commonmark", {"html": True}).enable(["table", "strikethrough"]).render(md)


@pytest.mark.parametrize(
    "text",
    [
        ATTACK,
        "<img src=x onerror=alert(1)>",
        "[click](javascript:alert(1))",
        "![x](http://evil.example/x.png)",
        "**bold** _it_ `code` # head\n\n<script>x</script>",
        "http://evil.example and www.evil.example",
        "&lt;script&gt; stays text",
        "a\\",
    ],
)
def test_caption_markdown_is_inert_and_shows_the_text(text: str) -> None:
    md = caption_markdown(text)
    assert md.startswith("> **Class:** ")
    body = plain_markdown(text)
    assert "<" not in body and ">" not in body and "\n" not in body
    html = _render(body)
    for tag in ("<iframe", "<script", "<img", "<a ", "<strong", "<em", "<code", "<h1"):
        assert tag not in html, f"{text!r} rendered markup {tag}: {html}"
    # what a reader sees is the text itself (whitespace collapsed onto one line)
    shown = html.removeprefix("<p>").removesuffix("</p>\n")
    import html as html_lib

    assert html_lib.unescape(shown) == " ".join(text.split())


def test_caption_markdown_of_nothing_is_empty_and_surrogates_are_replaced() -> None:
    assert caption_markdown("") == "" and caption_markdown(" \n ") == ""
    assert plain_markdown("a\ud800b") == "a\ufffdb"
    assert plain_markdown("x\u202ey") == "x y"  # a bidi override cannot reorder the text


# --- 3. advance in chunks ---------------------------------------------------------------------
def test_advance_in_chunks_equals_stepping_one_by_one() -> None:
    a = LessonRun("icr", {"steer": 0.4})
    b = LessonRun("icr", {"steer": 0.4})
    a.advance(7.3)
    for _ in range(round(7.3 / b.lesson.dt)):
        b.step_once()
    assert a.t == b.t
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.history.t, b.history.t)
    np.testing.assert_array_equal(a.history.states, b.history.states)
    assert a.readouts() == b.readouts()


def test_another_thread_takes_the_lock_while_a_long_advance_runs() -> None:
    run = LessonRun("slip-curve")  # the slowest lesson to step: seconds for 60 s
    n = round(60.0 / run.lesson.dt)
    worker = threading.Thread(target=run.advance, args=(60.0,))
    worker.start()
    waits = []
    seen = []
    try:
        time.sleep(0.05)
        for _ in range(10):
            t0 = time.perf_counter()
            assert run.lock.acquire(timeout=5.0), "the lock was never released"
            try:
                waits.append(time.perf_counter() - t0)
                seen.append(run.t)
            finally:
                run.lock.release()
            time.sleep(0.01)
    finally:
        worker.join(timeout=60)
    assert not worker.is_alive()
    assert 0 < seen[0] < 60.0 - 1e-9, f"the lock was taken only after the advance: {seen}"
    assert max(waits) < 0.5, f"waited {max(waits):.3f} s for the lock during advance"
    assert run.t == pytest.approx(n * run.lesson.dt)


def test_a_reset_during_an_advance_ends_it() -> None:
    run = LessonRun("slip-curve")
    worker = threading.Thread(target=run.advance, args=(60.0,))
    worker.start()
    time.sleep(0.1)
    run.reset()
    worker.join(timeout=60)
    assert run.t < 30.0, "the advance went on from the reset state"


# --- 5. 4xx, never 500, for what JSON cannot carry --------------------------------------------
def _state(c: TestClient) -> tuple[dict, dict]:
    return c.get("/api/lessons/icr/params").json(), c.get("/api/lessons/icr/state").json()


@pytest.mark.parametrize(
    ("method", "path", "body", "named"),
    [
        ("patch", "/api/lessons/icr/params", '{"\\ud800": 1}', "'\\\\ud800'"),
        ("patch", "/api/lessons/icr/params", '{"steer": 0.1, "\\udfff": 1}', "'\\\\udfff'"),
        ("patch", "/api/lessons/icr/params", '{"vehicle": "\\ud800"}', "'vehicle'"),
        ("patch", "/api/lessons/icr/params", '{"steer": 0.2, "vehicle": "a\\udc00"}', "vehicle"),
        ("patch", "/api/lessons/icr/params", '{"steer": ' + BIG_INT + "}", "steer"),
        ("patch", "/api/lessons/icr/params", '{"steer": -' + BIG_INT + "}", "steer"),
        ("patch", "/api/lessons/icr/params", '{"speed": ' + BIG_INT + ', "steer": 0.2}', "speed"),
        ("put", "/api/lessons/icr/caption", '{"text": "\\ud800"}', "'text'"),
        ("put", "/api/lessons/icr/caption", '{"text": "ok \\udbff"}', "'text'"),
        ("post", "/api/lessons/icr/next/wait", '{"timeout": "\\ud800"}', "'timeout'"),
        ("put", "/api/lessons/icr/speed", '{"speed": ' + BIG_INT + "}", "speed"),
        ("post", "/api/lessons/icr/advance", '{"seconds": ' + BIG_INT + "}", "seconds"),
    ],
)
def test_unrepresentable_values_are_a_4xx_naming_the_parameter(
    client: TestClient, method: str, path: str, body: str, named: str
) -> None:
    before = _state(client)
    r = client.request(method, path, content=body, headers=JSON)
    assert 400 <= r.status_code < 500, (r.status_code, r.text)
    detail = r.text
    assert named in detail, f"{named} not named in {detail}"
    assert _state(client) == before, "a refused request changed the class session"


def test_a_valid_surrogate_pair_is_a_character(client: TestClient) -> None:
    r = client.put("/api/lessons/icr/caption", content='{"text": "\\ud83d\\ude00"}', headers=JSON)
    assert r.status_code == 200 and r.json()["caption"] == "\U0001f600"
    client.put("/api/lessons/icr/caption", json={"text": ""})


def test_lone_surrogate_detector() -> None:
    assert lone_surrogate_in_json(b'{"a": "\\\\ud800"}') is None  # an escaped backslash
    assert lone_surrogate_in_json(b'{"a": ["x", {"b": "\\udfff"}]}') is not None
    assert lone_surrogate_in_json(b"not json \\ud800") is None  # left to the route's 4xx
    assert lone_surrogate_in_json(b'"\\ud800"') is not None


# --- 6. the Host check when bound to every address --------------------------------------------
ADDRS = {"127.0.0.1", "::1", "192.168.1.20", "fe80::1", "fd00::2", "10.1.2.3"}


def test_host_check_on_every_address_is_the_machine_addresses() -> None:
    v4 = set(hosts.allowed_hosts("0.0.0.0", 8000, addresses=ADDRS, names={"lab-pc"}))
    assert {"192.168.1.20:8000", "10.1.2.3:8000", "127.0.0.1:8000", "lab-pc:8000"} <= v4
    assert "[fd00::2]:8000" not in v4  # 0.0.0.0 serves IPv4 only
    assert not {"evil.example", "evil.example:8000", "192.168.1.21:8000"} & v4
    v6 = set(hosts.allowed_hosts("::", 8000, addresses=ADDRS, names={"lab-pc"}))
    assert {"[fd00::2]:8000", "[::1]:8000", "192.168.1.20:8000"} <= v6
    assert "evil.example:8000" not in v6
    # the machine's real addresses are found (loopback at least) and evil.example is not one
    real = hosts.allowed_hosts("0.0.0.0", 8123)
    assert "127.0.0.1:8123" in real and "evil.example:8123" not in real


def test_guard_on_every_address_refuses_a_foreign_host() -> None:
    allowed = hosts.allowed_hosts("0.0.0.0", 8000, addresses=ADDRS, names={"lab-pc"})
    with TestClient(create_app(None, allowed_hosts=allowed), base_url="http://x") as c:
        for host in ("192.168.1.20:8000", "lab-pc:8000", "127.0.0.1:8000"):
            assert c.get("/api/lessons", headers={"host": host}).status_code == 200, host
        for host in ("evil.example", "evil.example:8000", "192.168.1.20.evil.example:8000"):
            assert c.get("/api/lessons", headers={"host": host}).status_code == 403, host


def test_printed_url_host_is_reachable_by_students() -> None:
    assert hosts.public_host("0.0.0.0", {"127.0.0.1", "192.168.1.20", "fd00::2"}) == "192.168.1.20"
    assert hosts.public_host("::", {"127.0.0.1", "::1", "fd00::2"}) == "[fd00::2]"
    assert hosts.public_host("0.0.0.0", {"127.0.0.1", "fe80::1"}) == "127.0.0.1"  # no LAN
    assert hosts.public_host("127.0.0.2") == "127.0.0.2"
    assert hosts.public_host("::1") == "[::1]"
    assert "[::1]:9000" in hosts.allowed_hosts("::1", 9000)
    lan = hosts.public_host("0.0.0.0")  # on this machine: its LAN address when it has one
    assert lan == "127.0.0.1" or lan in {a for a in hosts.machine_addresses() if ":" not in a}


# --- 7. one Origin, one Host; Sec-Fetch-Site in any case; one reset ---------------------------
def test_two_origin_or_host_headers_are_refused(client: TestClient) -> None:
    before = _state(client)
    for headers in (
        [("origin", "http://evil.example"), ("origin", "http://testserver")],
        [("origin", "http://testserver"), ("origin", "http://testserver")],
        [("host", "testserver"), ("host", "testserver")],
    ):
        r = client.post("/api/lessons/icr/play", headers=headers)
        assert r.status_code == 403, (headers, r.status_code, r.text)
    assert client.get("/api/lessons", headers=[("host", "a"), ("host", "b")]).status_code == 403
    assert _state(client) == before


@pytest.mark.parametrize("value", ["CROSS-SITE", "Cross-Site", " cross-site "])
def test_sec_fetch_site_is_case_insensitive(client: TestClient, value: str) -> None:
    before = _state(client)
    r = client.post("/api/lessons/icr/play", headers={"sec-fetch-site": value})
    assert r.status_code == 403, r.text
    assert _state(client) == before


def test_api_reset_restores_1x_speed_like_the_viewer(client: TestClient) -> None:
    assert client.put("/api/lessons/icr/speed", json={"speed": 4.0}).json()["speed"] == 4.0
    client.patch("/api/lessons/icr/params", json={"steer": 0.3})
    state = client.post("/api/lessons/icr/reset").json()
    assert state["speed"] == 1.0 and state["playing"] is False and state["t"] == 0.0
    default = registry.get("icr").defaults()["steer"]
    assert client.get("/api/lessons/icr/params").json()["steer"] == default


@pytest.mark.parametrize(
    ("method", "path", "body", "says"),
    [
        ("put", "/api/lessons/icr/speed", '{"speed": true}', "valid number"),
        ("put", "/api/lessons/icr/speed", '{"speed": "2"}', "valid number"),
        ("post", "/api/lessons/icr/advance", '{"seconds": true}', "valid number"),
        ("post", "/api/lessons/icr/advance", '{"seconds": NaN}', "finite number"),
        ("post", "/api/lessons/icr/next/wait", '{"timeout": NaN}', "finite number"),
        ("put", "/api/lessons/icr/presenter", '{"on": 1e-400}', "valid boolean"),
        ("put", "/api/lessons/icr/presenter", '{"on": 1}', "valid boolean"),
        ("post", "/api/lessons/icr/next/wait", '{"timeout": 0.1, "fersh": true}', "Extra inputs"),
    ],
)
def test_bodies_are_taken_as_written(client, method, path, body, says) -> None:
    """true is no number, NaN gets "finite" (not "less than or equal to 60"), 1e-400 is no
    switch, and a misspelt field is an error instead of a silent default."""
    before = _state(client)
    r = getattr(client, method)(path, content=body, headers={"Content-Type": "application/json"})
    assert r.status_code == 422 and says in r.text, r.text
    assert _state(client) == before
