"""``/docs`` renders the API's operations in headless Chromium with every outside request
blocked (the context's route aborts and records them): Swagger UI comes from the lab itself."""

from __future__ import annotations

from typing import Any

import pytest
import screenshot as tools

pytestmark = pytest.mark.browser


def test_docs_render_the_operations_offline(lab: tools.LabServer, context: Any, net: Any) -> None:
    first = len(net.events)
    page = context.new_page()
    try:
        page.goto(lab.index_url + "docs")
        ops = page.locator(".opblock-summary-path")
        ops.first.wait_for(state="visible")
        paths = {ops.nth(k).get_attribute("data-path") for k in range(ops.count())}
        assert "/api/lessons" in paths and "/api/lessons/{lesson_id}/params" in paths, paths
        assert page.locator(".opblock-tag").count() >= 1
        assert "Failed to load API definition" not in page.inner_text("body")
        page.goto(lab.index_url + "redoc")  # redirects to the same local page
        page.locator(".opblock-summary-path").first.wait_for(state="visible")
        assert page.url.endswith("/docs"), page.url
    finally:
        page.close()
    mine = net.events[first:]
    assert any(url.endswith("/docs-assets/swagger-ui-bundle.js") for _, url in mine), mine
    outside = [e for e in net.outside if e in mine]
    assert not outside, f"/docs asked outside the machine: {outside}"
