"""The FastAPI app: the lesson index (``static/``) and the HTTP API.

Routes (see ``/docs`` for the OpenAPI page: Swagger UI from ``fastapi-offline``'s packaged
files under ``/docs-assets``, no CDN; ``/redoc`` redirects there):

* ``GET /``: the lesson index page (no CDN: every asset is served from ``static/``).
* ``GET /lab``: redirects to the viewer of the default lesson (``--lesson``).
* ``GET /api/lessons``: every lesson (id, title, summary, viewer_url, params, readouts).
* ``GET /api/lessons/{id}``: one lesson.
* ``/api/lessons/{id}/params|readouts|state|reset|play|pause|speed|advance|actions/{a}|
  trajectory|caption|presenter|next``: the lesson's class session (``wmr_lab.serve.api``).
* ``/api/demos``, ``/api/demos/{name}[/start|/step|/stop]``: registered demos.
"""

from __future__ import annotations

import contextlib
import math
import threading
from pathlib import Path
from typing import Any

from fastapi import FastAPI, HTTPException, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_swagger_ui_html, swagger_ui_default_parameters
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles

from wmr_lab.lab import registry
from wmr_lab.lab.classroom import Classroom
from wmr_lab.lab.lesson import Lesson, Param
from wmr_lab.serve.api import DemoRunner, make_router
from wmr_lab.serve.guard import Guard
from wmr_lab.serve.relay import (
    NetworkGate,
    RelaySettings,
    Roles,
    make_admit,
    make_relay_router,
    make_role_router,
)

STATIC_DIR = Path(__file__).resolve().parents[2] / "static"
DOCS_ASSETS_URL = "/docs-assets"


def docs_assets_dir() -> Path:
    """Swagger UI's JS, CSS and favicon, as packaged by ``fastapi-offline`` (no CDN)."""
    import fastapi_offline

    return Path(fastapi_offline.__file__).resolve().parent / "static"


def _json_safe(x: Any) -> Any:
    """Replace what JSON cannot carry (NaN, ±inf, exceptions) by readable strings."""
    if isinstance(x, float) and not math.isfinite(x):
        return repr(x)
    if isinstance(x, dict):
        return {str(k): _json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_safe(v) for v in x]
    if isinstance(x, str):
        return _text_safe(x)
    if isinstance(x, int | float | bool) or x is None:
        return x
    return _text_safe(str(x))


def _text_safe(text: str) -> str:
    """``text`` with any lone surrogate written as its escape (UTF-8 cannot carry one)."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        return text.encode("utf-8", "backslashreplace").decode("utf-8")
    return text


def param_spec(p: Param) -> dict[str, Any]:
    spec: dict[str, Any] = {
        "name": p.name,
        "label": p.label,
        "unit": p.unit,
        "kind": p.kind,
        "default": p.default,
        "hint": p.hint,
    }
    if p.kind == "float":
        spec.update(min=p.min, max=p.max, step=p.step)
        if p.display_unit:
            spec.update(display_unit=p.display_unit, display_scale=p.display_scale)
    elif p.kind == "choice":
        spec.update(choices=list(p.choices), min=None, max=None, step=None)
    else:
        spec.update(min=None, max=None, step=None)
    return spec


def lesson_spec(lesson: Lesson, viewer_url: str | None) -> dict[str, Any]:
    return {
        "id": lesson.id,
        "title": lesson.title,
        "summary": lesson.summary,
        "viewer_url": viewer_url,
        "thumbnail": f"/static/thumbs/{lesson.id}.svg",
        "params": [param_spec(p) for p in lesson.params],
        "readouts": [
            {"name": r.name, "label": r.label, "unit": r.unit} for r in lesson.readout_specs
        ],
        "actions": [{"name": a.name, "label": a.label} for a in lesson.actions],
        "exercises": [{"id": e.id, "prompt": e.prompt} for e in lesson.exercises],
    }


def create_app(
    lab: Any | None = None,
    default_lesson: str | None = None,
    *,
    token: str | None = None,
    allowed_hosts: list[str] | None = None,
    join_code: str | None = None,
    relay_settings: RelaySettings | None = None,
    heavy_reads: tuple[float, float] = (4.0, 10.0),
) -> FastAPI:
    """The app. ``lab`` (a :class:`wmr_lab.serve.live.Lab`) is started and stopped with the app.

    ``token``: required on every state-changing request (network mode). ``allowed_hosts``: the
    ``Host`` values this lab answers to (others get 403); see :mod:`wmr_lab.serve.guard`.
    """

    classroom_lessons = lab.lessons if lab is not None else registry.all_lessons()
    classroom = lab.classroom if lab is not None else Classroom(classroom_lessons)
    demo_runner = DemoRunner()
    shutting_down = threading.Event()  # set when the server begins to stop (see cli.serve)

    @contextlib.asynccontextmanager
    async def lifespan(_app: FastAPI):
        if lab is not None and not lab.servers:
            lab.start()
        if lab is None:
            classroom.start_loop()
        shutting_down.clear()
        try:
            yield
        finally:
            shutting_down.set()
            demo_runner.stop_all()
            if lab is not None:
                lab.stop()
            else:
                classroom.stop_loop()

    app = FastAPI(
        title="WMR Lab",
        description="Kinematics and slip dynamics of wheeled mobile robots: lessons and API.",
        version="0.1.0",
        lifespan=lifespan,
        docs_url=None,  # served below from packaged files: FastAPI's own pages use a CDN
        redoc_url=None,
    )
    lessons = classroom_lessons

    @app.exception_handler(RequestValidationError)
    async def validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
        # FastAPI's own 422, made safe for bodies holding NaN/inf (its default handler
        # would fail to serialise the echoed input and answer 500)
        return JSONResponse(
            status_code=422, content={"detail": jsonable_encoder(_json_safe(exc.errors()))}
        )

    by_id = {lesson.id: lesson for lesson in lessons}

    def viewer_url(lesson_id: str) -> str | None:
        return lab.viewer_url(lesson_id) if lab is not None else None

    def find(lesson_id: str) -> Lesson:
        if lesson_id not in by_id:
            raise HTTPException(404, f"no lesson {lesson_id!r}; known: {', '.join(by_id)}")
        return by_id[lesson_id]

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(STATIC_DIR / "index.html", media_type="text/html")

    @app.get("/favicon.ico", include_in_schema=False)
    def favicon() -> FileResponse:  # asked for by every browser (the viewer page too)
        return FileResponse(STATIC_DIR / "favicon.svg", media_type="image/svg+xml")

    @app.get("/docs", include_in_schema=False)
    def docs() -> HTMLResponse:
        """Swagger UI, every asset from this server (no CDN, no web fonts, no validator)."""
        return get_swagger_ui_html(
            openapi_url=app.openapi_url or "/openapi.json",
            title=f"{app.title} - API",
            swagger_js_url=f"{DOCS_ASSETS_URL}/swagger-ui-bundle.js",
            swagger_css_url=f"{DOCS_ASSETS_URL}/swagger-ui.css",
            swagger_favicon_url=f"{DOCS_ASSETS_URL}/favicon.png",
            # validatorUrl null: Swagger UI would otherwise fetch a badge from swagger.io
            swagger_ui_parameters={**swagger_ui_default_parameters, "validatorUrl": None},
        )

    @app.get("/redoc", include_in_schema=False)
    def redoc() -> RedirectResponse:
        """ReDoc is not shipped (its bundle links outside): the API docs are at ``/docs``."""
        return RedirectResponse("/docs")

    @app.get("/lab", include_in_schema=False)
    def open_lab() -> RedirectResponse:
        target = default_lesson or lessons[0].id
        url = viewer_url(target)
        if url is None:
            raise HTTPException(503, "the viewers are not running (app created without a lab)")
        return RedirectResponse(url)

    @app.get("/api/lessons")
    def list_lessons() -> list[dict[str, Any]]:
        """Every lesson in index order, with its parameter and readout specs."""
        return [lesson_spec(lesson, viewer_url(lesson.id)) for lesson in lessons]

    @app.get("/api/lessons/{lesson_id}")
    def get_lesson(lesson_id: str) -> dict[str, Any]:
        """One lesson's description."""
        lesson = find(lesson_id)
        return lesson_spec(lesson, viewer_url(lesson.id))

    app.include_router(make_router(classroom, demo_runner, shutting_down))
    # network mode (a token): students join with the class link, the instructor logs in once
    roles = Roles(network=token is not None, token=token, join_code=join_code)
    app.include_router(make_role_router(roles))
    if lab is not None:  # the viewers, on this one port (wmr_lab.serve.relay)
        hosts = {h.lower() for h in allowed_hosts} if allowed_hosts else None
        app.include_router(make_relay_router(lab, make_admit(roles, hosts), relay_settings))
    app.add_middleware(
        Guard,
        token=token,
        allowed_hosts=allowed_hosts,
        heavy_rate=heavy_reads[0],  # trajectory/export GETs per second per client
        heavy_burst=heavy_reads[1],
    )
    app.add_middleware(NetworkGate, roles=roles)  # outermost: runs before the guard
    app.mount(DOCS_ASSETS_URL, StaticFiles(directory=docs_assets_dir()), name="docs-assets")
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    app.state.lab = lab
    app.state.roles = roles
    app.state.classroom = classroom
    app.state.demo_runner = demo_runner
    app.state.shutting_down = shutting_down
    app.state.find_lesson = find
    return app
