"""schemathesis against the explorer's own OpenAPI schema (in-process ASGI):
requests generated from the schema, valid ones and ones that break it, on
every operation. No answer may be a server error; every answer must match
what the schema says of its status code, content type, headers and body; a
request that breaks the schema must be refused.

Not checked: that every schema-valid request succeeds. The schema states each
value's type and range, not the rules between values (a rough interface
refuses η = 1, 'material' of subsurface must name a preset) nor what an
uploaded file holds; gonio.load checks those and the answer is a documented
400 that names the problem."""

from __future__ import annotations

import atexit
import collections
import os
import sys

import pytest

schemathesis = pytest.importorskip("schemathesis", reason="make test installs schemathesis (the [test] extra)")
from hypothesis import HealthCheck, settings  # noqa: E402

from gonio.explorer import Limits, create_app  # noqa: E402

# The long run (`make explore-schema`): schemathesis's coverage phase too, every
# boundary and type variant of every field (about 5,500 requests per BSDF route;
# /api/check excepted).
FULL = os.environ.get("GONIO_SCHEMATHESIS_FULL") == "1"
EXAMPLES = int(os.environ.get("GONIO_SCHEMATHESIS_EXAMPLES", "60"))

# TestClient's requests name the host 'testserver': the only name this app answers to.
APP = create_app(None, Limits(max_upload=1 << 20, max_concurrent=2), hosts=("testserver",))
NOT_CHECKED = [schemathesis.checks.positive_data_acceptance]


def _schema(coverage: bool):
    s = schemathesis.openapi.from_asgi("/openapi.json", APP)
    s.config.generation.update(modes=[schemathesis.GenerationMode.POSITIVE, schemathesis.GenerationMode.NEGATIVE],
                               max_examples=EXAMPLES, deterministic=True)
    s.config.phases.coverage.enabled = coverage
    return s


# /api/fit runs gonio.fit (tens of seconds per valid body): its answers are tested in test_explorer.py
others = _schema(FULL).exclude(path="/api/check").exclude(path="/api/fit")
# gonio.check takes seconds per valid BSDF: fewer examples, and never the coverage phase
check_only = _schema(False).include(path="/api/check")


# answers per (route, status), printed at the end of the module (for the long run's report)
ANSWERS: collections.Counter = collections.Counter()


def _report_answers():
    if ANSWERS:
        routes = sorted({p for p, _ in ANSWERS})
        lines = [f"  {p}: " + ", ".join(f"{c} × {n}" for (q, c), n in sorted(ANSWERS.items()) if q == p) for p in routes]
        sys.__stderr__.write(f"\nschemathesis: {sum(ANSWERS.values())} requests\n" + "\n".join(lines) + "\n")


atexit.register(_report_answers)


@others.parametrize()
@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True, database=None)
def test_api_conforms_to_its_schema(case):
    ANSWERS[(case.path, case.call_and_validate(excluded_checks=NOT_CHECKED).status_code)] += 1


@check_only.parametrize()
@settings(max_examples=max(2, EXAMPLES // 5), deadline=None, suppress_health_check=list(HealthCheck), derandomize=True, database=None)
def test_check_api_conforms_to_its_schema(case):
    ANSWERS[(case.path, case.call_and_validate(excluded_checks=NOT_CHECKED).status_code)] += 1


# ------------------------------------------------- what schemathesis found, kept
def _post(path, body):
    import asyncio

    import httpx

    async def go():
        async with httpx.AsyncClient(transport=httpx.ASGITransport(app=APP), base_url="http://testserver") as c:
            return await c.post(path, json=body)

    return asyncio.run(go())


def test_a_boolean_is_not_a_number():
    """Found by schemathesis: pydantic's lax mode took `false` for the angle 0 and `true` for n = 1."""
    for body in ({"phi_i": False}, {"theta_i": True}, {"n": True}, {"n": 361.0}, {"theta_i": "45"}):
        r = _post("/api/polar", {"bsdf": {"type": "diffuse"}, **body})
        assert r.status_code == 422, (body, r.text)
    assert _post("/api/polar", {"bsdf": {"type": "diffuse"}, "theta_i": 45, "n": 5}).status_code == 200


def test_every_route_documents_its_answers():
    """Found by schemathesis: 400, 403, 413 and 503 were sent but not in the schema."""
    doc = APP.openapi()
    for path, ops in doc["paths"].items():
        for op in ops.values():
            codes = set(op["responses"])
            assert "200" in codes and "400" in codes, (path, codes)
            if op.get("requestBody"):
                assert {"413", "422"} <= codes, (path, codes)
    assert "BSDF" in doc["components"]["schemas"]
    variants = {v["title"] for v in doc["components"]["schemas"]["BSDF"]["oneOf"]}
    import gonio

    assert variants == {m["name"] for m in gonio.models()}
