"""Fuzz the HTTP API from its own OpenAPI schema (schemathesis): no input ever gets a 500."""

from __future__ import annotations

import schemathesis
from hypothesis import HealthCheck, settings

from wmr_lab.serve.web import create_app

app = create_app(None)
schema = schemathesis.openapi.from_asgi("/openapi.json", app)


# the long-poll "wait for Next" would just sleep out its timeout on every example
@schema.exclude(path_regex=r".*/next/wait$").parametrize()
@settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_input_gets_a_500(case) -> None:
    response = case.call()
    assert response.status_code < 500, (case.method, case.path, response.text[:300])
    if response.status_code == 422 or response.status_code == 404:
        body = response.json()
        assert body.get("detail"), "a rejection must say what and why"
