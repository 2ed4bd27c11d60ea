"""The FastAPI app: the index page works offline, the lesson API answers with the declared specs.

Two apps: ``create_app(None)`` (no viewers; ``viewer_url`` is null) and ``create_app(lab)`` with a
real :class:`wmr_lab.serve.live.Lab` on OS-assigned free ports, started and stopped by the app's
lifespan (the ports are free again afterwards).
"""

from __future__ import annotations

import math
import re

import pytest
from fastapi.testclient import TestClient

from tests.support import Refs
from wmr_lab.lab import registry
from wmr_lab.serve.live import Lab
from wmr_lab.serve.web import create_app

LESSONS = registry.all_lessons()
IDS = [lesson.id for lesson in LESSONS]
URL = re.compile(r"""(?:https?:)?//([A-Za-z0-9.\-\[\]:]+)""")
LOCAL_HOSTS = {"127.0.0.1", "localhost"}
# XML namespace identifiers are names, not fetched resources
NAMESPACES = ("http://www.w3.org/2000/svg", "http://www.w3.org/1999/xlink")


@pytest.fixture(scope="module")
def client() -> TestClient:
    with TestClient(create_app(None)) as c:
        yield c


@pytest.fixture(scope="module")
def lab_client(ports) -> tuple[TestClient, Lab]:
    lab = Lab(host="127.0.0.1", lessons=LESSONS, base_url="http://127.0.0.1:8000")
    with TestClient(create_app(lab)) as c:
        internal = [lab.internal_port(i) for i in IDS]
        yield c, lab
    for port in internal:
        assert ports.bindable(port), f"internal viewer port {port} still busy after shutdown"


def external_urls(text: str) -> list[str]:
    for ns in NAMESPACES:
        text = text.replace(f'"{ns}"', '""').replace(f"'{ns}'", "''")
    hosts = []
    for m in URL.finditer(text):
        host = m.group(1).split(":")[0] if not m.group(1).startswith("[") else m.group(1)
        if host not in LOCAL_HOSTS:
            hosts.append(m.group(0))
    return hosts


def test_index_is_html_and_offline(client: TestClient) -> None:
    r = client.get("/")
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/html")
    html = r.text
    assert "<html" in html.lower() and "WMR Lab" in html
    parser = Refs(("src", "href"))
    parser.feed(html)
    local = [ref for ref in parser.refs if ref.startswith("/")]
    assert any(ref.endswith(".js") for ref in local), "index loads its script from static/"
    assert any(ref.endswith(".css") for ref in local), "index loads its stylesheet from static/"
    texts = {"/": html}
    for ref in local:
        if ref.startswith("/static/"):
            res = client.get(ref)
            assert res.status_code == 200, f"{ref}: {res.status_code}"
            texts[ref] = res.text
    for lesson_id in IDS:
        thumb = f"/static/thumbs/{lesson_id}.svg"
        res = client.get(thumb)
        assert res.status_code == 200, f"lesson {lesson_id} has no thumbnail {thumb}"
        assert "<svg" in res.text
        texts[thumb] = res.text
    for path, text in texts.items():
        found = external_urls(text)
        assert not found, f"{path} refers outside this machine: {found[:5]}"
        assert "@import" not in text or "url(http" not in text


def test_external_url_detector() -> None:
    """The detector itself: catches CDN references, allows same-origin and SVG namespaces."""
    assert external_urls('<script src="https://cdn.example.com/x.js">')
    assert external_urls("@import url(//fonts.googleapis.com/css)")
    assert not external_urls('<svg xmlns="http://www.w3.org/2000/svg"><a href="/api/lessons">')
    assert not external_urls('fetch("http://127.0.0.1:8080/")')


def check_spec(spec: dict, lesson_id: str) -> None:
    lesson = registry.get(lesson_id)
    assert spec["id"] == lesson.id
    assert spec["title"] == lesson.title
    assert spec["summary"] == lesson.summary and spec["summary"].strip()
    assert [p["name"] for p in spec["params"]] == [p.name for p in lesson.params]
    for got, p in zip(spec["params"], lesson.params, strict=True):
        for key in ("name", "label", "unit", "min", "max", "step", "default"):
            assert key in got, f"{lesson_id}.{p.name}: param spec lacks {key!r}"
        assert got["label"] == p.label and got["unit"] == p.unit
        if p.kind == "float":
            assert math.isclose(got["min"], p.min) and math.isclose(got["max"], p.max)
            assert math.isclose(got["step"], p.step)
            assert math.isclose(got["default"], float(p.default))
        else:
            assert got["default"] == p.default
    names = [r["name"] if isinstance(r, dict) else r for r in spec["readouts"]]
    assert names == [r.name for r in lesson.readout_specs]


def test_list_lessons_without_lab(client: TestClient) -> None:
    r = client.get("/api/lessons")
    assert r.status_code == 200
    data = r.json()
    assert [d["id"] for d in data] == IDS, "every registered lesson, in index order"
    for d in data:
        check_spec(d, d["id"])
        assert d["viewer_url"] is None


def test_list_lessons_with_lab(lab_client: tuple[TestClient, Lab]) -> None:
    c, lab = lab_client
    data = c.get("/api/lessons").json()
    assert [d["id"] for d in data] == IDS
    for d in data:
        check_spec(d, d["id"])  # one port: every viewer is a path of the lab's own address
        assert d["viewer_url"] == f"http://127.0.0.1:8000/lessons/{d['id']}/"
    assert set(lab.servers) == set(IDS), "the lifespan started one viewer per lesson"
    internal = {lab.internal_port(i) for i in IDS}
    assert len(internal) == len(IDS) and 8000 not in internal  # OS-assigned, never announced
    for lesson_id in IDS:
        page = c.get(f"/lessons/{lesson_id}/")
        assert page.status_code == 200 and b"<html" in page.content[:200].lower()


@pytest.mark.parametrize("lesson_id", IDS)
def test_one_lesson(client: TestClient, lesson_id: str) -> None:
    r = client.get(f"/api/lessons/{lesson_id}")
    assert r.status_code == 200
    check_spec(r.json(), lesson_id)


def test_unknown_lesson_is_404_naming_known_ids(client: TestClient) -> None:
    r = client.get("/api/lessons/no-such-lesson")
    assert r.status_code == 404
    detail = r.json()["detail"]
    assert "no-such-lesson" in detail
    for lesson_id in IDS:
        assert lesson_id in detail, f"404 message does not list {lesson_id!r}: {detail}"


def test_lab_redirects_to_default_viewer(lab_client: tuple[TestClient, Lab]) -> None:
    c, lab = lab_client
    r = c.get("/lab", follow_redirects=False)
    assert r.status_code in (302, 307)
    assert r.headers["location"] == lab.viewer_url(IDS[0])


def test_lab_without_viewers_is_503(client: TestClient) -> None:
    assert client.get("/lab", follow_redirects=False).status_code == 503


def test_exercises_are_listed_and_checked_on_the_class_session(client: TestClient) -> None:
    for lesson in LESSONS:
        listed = client.get(f"/api/lessons/{lesson.id}/exercises").json()
        assert listed == [{"id": e.id, "prompt": e.prompt} for e in lesson.exercises]
        assert len(listed) >= 3
        spec = next(d for d in client.get("/api/lessons").json() if d["id"] == lesson.id)
        assert spec["exercises"] == listed and "try_this" not in spec
        for e in listed:
            r = client.post(f"/api/lessons/{lesson.id}/exercises/{e['id']}/check")
            assert r.status_code == 200, r.text
            body = r.json()
            assert isinstance(body["passed"], bool)
            assert body["message"].startswith("Yes, because" if body["passed"] else "Not yet:")
    first = LESSONS[0].exercises[0].id
    r = client.post(f"/api/lessons/{LESSONS[0].id}/exercises/{first[:-1]}X/check")
    assert r.status_code == 404 and first in r.json()["detail"]  # names the known ones
    assert client.post("/api/lessons/nope/exercises/x/check").status_code == 404


def test_export_gives_one_html_file_of_the_class_run(client: TestClient) -> None:
    client.post("/api/lessons/icr/reset")
    client.post("/api/lessons/icr/advance", json={"seconds": 2.0})
    r = client.get("/api/lessons/icr/export?seconds=2")
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith("text/html")
    assert 'filename="icr-run.html"' in r.headers["content-disposition"]
    page = r.text
    lesson = registry.get("icr")
    assert lesson.title in page and 'id="wmr-export"' in page
    assert "data:text/csv;base64," in page  # the trajectory rides along
    assert external_urls(page.split('id="wmr-export"', 1)[1]) == []  # our part refers out nowhere
    assert client.get("/api/lessons/icr/export?seconds=61").status_code == 422
    assert client.get("/api/lessons/icr/export?seconds=nan").status_code == 422
    assert client.get("/api/lessons/nope/export").status_code == 404


def test_run_to_html_is_the_same_page_as_the_export() -> None:
    import wmr_lab

    run = wmr_lab.open_lesson("trailer", speed=-1.5)
    run.advance(3.0)
    page = run.to_html(3.0)
    assert "Truck and trailer" in page and "Speed v" in page and "-1.5 m/s" in page


def test_the_browser_finds_a_favicon(client) -> None:
    """Every browser asks for /favicon.ico (the index and viser's viewer page): a 404 there was
    the one error in a clean page's console. The index also links it."""
    r = client.get("/favicon.ico")
    assert r.status_code == 200 and r.headers["content-type"].startswith("image/svg+xml")
    assert r.content.startswith(b"<svg")
    assert 'href="/static/favicon.svg"' in client.get("/").text
