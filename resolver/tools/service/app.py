"""The HTTP service: ``resolver serve``, a FastAPI application on uvicorn.

Endpoints (prefix ``/v1``): ``GET health``, ``GET arms``, ``POST ik``, ``POST arcs``,
``POST resolve``, ``POST jobs``, ``GET jobs/{id}``, ``DELETE jobs/{id}``; the schema is at
``/openapi.json`` and browsable at ``/docs``. Every error body is
``{"error": kind, "detail": ...}``; see :mod:`resolver.tools.service.models`.

Request bodies are read and validated by hand (not by FastAPI), so that they get the problem
files' validation and messages, the size limit is enforced while reading, and no request can
name a file on the server. The OpenAPI document still describes every body.
"""

from __future__ import annotations

import argparse
import asyncio
import hmac
import sys
from contextlib import asynccontextmanager
from typing import Annotated, Any

from fastapi import FastAPI, Path, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from starlette.exceptions import HTTPException as StarletteHTTPException

import resolver as rs

from . import work
from .fastpath import FastPath
from .jobs import FINAL, JobRunner, JobStore
from .limits import Settings, settings_from_args
from .models import (
    ArcsResponse,
    Arms,
    ErrorBody,
    Health,
    IKResponse,
    JobAccepted,
    JobBody,
    ResolutionBody,
)
from .pool import Cancelled, QueueFull, TimeLimit, WorkerFailed, WorkerPool
from .schema import request_schemas

JobId = Annotated[str, Path(pattern="^[0-9a-f]{32}$", description="a job id: 32 hex digits")]
RETRY_AFTER = 1
"""s a client is told to wait after a 503 (queue full)."""

_KINDS = {
    400: "invalid_input",
    401: "unauthorized",
    404: "not_found",
    405: "method_not_allowed",
    409: "conflict",
    413: "too_large",
    422: "invalid_input",
    503: "busy",
    504: "timeout",
}


class ApiError(Exception):
    """An error response: status, kind, detail and extra headers."""

    def __init__(
        self, status: int, kind: str, detail: Any, headers: dict[str, str] | None = None
    ) -> None:
        super().__init__(detail)
        self.status, self.kind, self.detail, self.headers = status, kind, detail, headers or {}


def _json(body: Any, status: int = 200, headers: dict[str, str] | None = None) -> Response:
    content = body if isinstance(body, bytes) else work.dumps(body)
    return Response(content, status, headers=headers, media_type="application/json")


def _error(status: int, kind: str, detail: Any, headers: dict[str, str] | None = None) -> Response:
    return _json({"error": kind, "detail": detail}, status, headers)


def _fields(errors) -> list[dict[str, str]]:
    return [{"path": path, "message": message} for path, message in errors]


# ---------------------------------------------------------------- authentication


class _Auth:
    """Pure ASGI middleware: ``Authorization: Bearer <token>`` on every path but health."""

    def __init__(self, app, token: str) -> None:
        self.app = app
        self.expected = b"Bearer " + token.encode()

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http" or scope["path"] == "/v1/health":
            await self.app(scope, receive, send)
            return
        given = b""
        for name, value in scope["headers"]:
            if name == b"authorization":
                given = value
        if hmac.compare_digest(given, self.expected):
            await self.app(scope, receive, send)
            return
        detail = "missing or wrong 'Authorization: Bearer <token>' header"
        response = _error(401, "unauthorized", detail, {"WWW-Authenticate": "Bearer"})
        await response(scope, receive, send)


# ---------------------------------------------------------------- the application


class _Service:
    """What the routes share: settings, the pool, the job store and runner."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.limits = settings.limits
        self.pool = WorkerPool(
            settings.workers, settings.limits.queue_size, settings.worker_niceness
        )
        self.store: JobStore | None = None
        self.runner: JobRunner | None = None

    async def start(self) -> None:
        self.store = JobStore(self.settings.data)
        await self.pool.start()
        self.runner = JobRunner(self.store, self.pool, self.limits)
        resumed = self.runner.resume()
        s = self.settings
        print(
            f"resolver serve: http://{s.host}:{s.port} ({s.workers} workers, jobs in "
            f"{self.store.path}, {resumed} resumed)",
            file=sys.stderr,
            flush=True,
        )

    async def stop(self) -> None:
        if self.runner is not None:
            await self.runner.close()
        await self.pool.close()
        if self.store is not None:
            self.store.close()

    async def body(self, request: Request) -> bytes:
        """The request body, refused with 413 past the size limit (also while reading)."""
        limit = self.limits.max_body
        declared = request.headers.get("content-length")
        if declared is not None and declared.isdigit() and int(declared) > limit:
            raise ApiError(413, "too_large", f"the body has {declared} bytes, the limit is {limit}")
        chunks, size = [], 0
        async for chunk in request.stream():
            size += len(chunk)
            if size > limit:
                raise ApiError(413, "too_large", f"the body exceeds the limit of {limit} bytes")
            chunks.append(chunk)
        return b"".join(chunks)

    async def in_worker(self, kind: str, body: bytes) -> bytes:
        """Run a request in the pool, its errors turned into responses."""
        try:
            return await self.pool.run(kind, body, self.limits, timeout=self.limits.time_limit)
        except QueueFull as exc:
            raise ApiError(503, "busy", str(exc), {"Retry-After": str(RETRY_AFTER)}) from None
        except TimeLimit as exc:
            raise ApiError(504, "timeout", f"the request {exc}; its worker was freed") from None
        except Cancelled as exc:
            raise ApiError(503, "busy", str(exc), {"Retry-After": str(RETRY_AFTER)}) from None
        except WorkerFailed as exc:
            if exc.kind == "invalid":
                raise ApiError(422, "invalid_input", _fields(exc.errors)) from None
            if exc.kind == "invalid_input":
                raise ApiError(422, "invalid_input", _fields([("(body)", str(exc))])) from None
            raise ApiError(500, "internal", str(exc)) from None

    def health(self) -> dict[str, Any]:
        runner = self.runner
        return {
            "status": "ok",
            "version": rs.__version__,
            "workers": self.pool.workers,
            "workers_busy": self.pool.busy,
            "workers_free": self.pool.free,
            "requests_queued": self.pool.requests_queued,
            "jobs_queued": runner.queued if runner else 0,
            "jobs_running": runner.running if runner else 0,
        }

    def job_body(self, row: dict[str, Any]) -> bytes:
        progress = None
        if row["state"] == "running" and self.runner is not None:
            stage = self.runner.progress.get(row["id"])
            if stage is not None:
                progress = dict(zip(("stage", "done", "total"), stage, strict=True))
        error = None
        if row["error"] is not None:
            error = {"error": row["error"], "detail": row["detail"] or ""}
        head = {
            "id": row["id"],
            "state": row["state"],
            "created": row["created"],
            "updated": row["updated"],
            "progress": progress,
            "error": error,
        }
        # The stored result is already JSON: splice it in rather than parse and re-encode it.
        result = bytes(row["result"]) if row["result"] is not None else b"null"
        return work.dumps(head)[:-1] + b',"result":' + result + b"}"


def _ik(body: bytes) -> bytes:
    return work.ik(work.parse_json(body))


def _body_doc(model: str) -> dict[str, Any]:
    schema = {"$ref": f"#/components/schemas/{model}"}
    return {"requestBody": {"required": True, "content": {"application/json": {"schema": schema}}}}


def _errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    docs = {
        401: "missing or wrong bearer token",
        404: "no such job",
        409: "the job has finished",
        413: "body too large",
        422: "invalid body or job id: every field at fault with its path",
        503: "queue full (see Retry-After)",
        504: "past the time limit",
    }
    return {code: {"model": ErrorBody, "description": docs[code]} for code in codes}


def create_app(settings: Settings | None = None) -> FastAPI:
    """The FastAPI application; its lifespan starts and stops the workers and the job store.

    Args:
        settings: how to run; the defaults of :class:`~resolver.tools.service.limits.Settings`
            when None.
    """
    service = _Service(settings or Settings())

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        await service.start()
        try:
            yield
        finally:
            await service.stop()

    app = FastAPI(
        title="resolver",
        version=rs.__version__,
        description="Closed-form redundancy resolution for 7-DoF SRS arms (KUKA LBR iiwa). "
        "Units: m, s and rad, except keys ending in _deg (degrees).",
        lifespan=lifespan,
        redoc_url=None,
    )
    app.state.service = service
    # Answered by the fast path; the routes below document them (and serve them without it).
    fast = {
        ("GET", "/v1/health"): lambda body: work.dumps(service.health()),
        ("POST", "/v1/ik"): _ik,
    }
    app.add_middleware(FastPath, routes=fast, max_body=service.limits.max_body)
    if service.settings.token:  # added last, so it runs first
        app.add_middleware(_Auth, token=service.settings.token)

    @app.exception_handler(ApiError)
    async def _api_error(request: Request, exc: ApiError) -> Response:
        return _error(exc.status, exc.kind, exc.detail, exc.headers)

    @app.exception_handler(rs.ProblemError)
    async def _problem_error(request: Request, exc: rs.ProblemError) -> Response:
        return _error(422, "invalid_input", _fields(exc.errors))

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(request: Request, exc: StarletteHTTPException) -> Response:
        kind = _KINDS.get(exc.status_code, "invalid_input" if exc.status_code < 500 else "internal")
        return _error(exc.status_code, kind, str(exc.detail), exc.headers)

    @app.exception_handler(RequestValidationError)
    async def _validation_error(request: Request, exc: RequestValidationError) -> Response:
        errors = [(".".join(str(p) for p in e["loc"]), e["msg"]) for e in exc.errors()]
        return _error(422, "invalid_input", _fields(errors))

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception) -> Response:
        return _error(500, "internal", f"{type(exc).__name__}: {exc}")

    @app.get("/v1/health", response_model=Health, tags=["service"])
    async def health() -> Response:
        """Status, version, workers busy and free, requests and jobs waiting (no token)."""
        return _json(service.health())

    @app.get("/v1/arms", response_model=Arms, responses=_errors(401), tags=["arms"])
    async def arms() -> Response:
        """The arm presets and their parameters (m, rad, rad/s)."""
        out = {}
        for name, make in (("iiwa14", rs.Arm.iiwa14), ("iiwa7", rs.Arm.iiwa7)):
            arm = make()
            out[name] = {
                "name": arm.name,
                **{k: float(getattr(arm, k)) for k in ("d_bs", "d_se", "d_ew", "d_wf")},
                "signs": [int(s) for s in arm.signs],
                "lower": arm.lower,
                "upper": arm.upper,
                "velocity": arm.velocity,
            }
        return _json({"arms": out})

    @app.post(
        "/v1/ik",
        response_model=IKResponse,
        responses=_errors(401, 413, 422),
        openapi_extra=_body_doc("IKRequest"),
        tags=["arms"],
    )
    async def ik(request: Request) -> Response:
        """The IK solutions of a TCP pose at redundancy angle α: all 8, or one configuration's.
        An unreachable pose is an answer with ``reachable`` false."""
        return _json(_ik(await service.body(request)))

    @app.post(
        "/v1/arcs",
        response_model=ArcsResponse,
        responses=_errors(401, 413, 422, 503, 504),
        openapi_extra=_body_doc("ArcsRequest"),
        tags=["arms"],
    )
    async def arcs(request: Request) -> Response:
        """The feasible α of one pose per configuration, with the cause of every forbidden arc
        (joint limits and, with a scene, obstacles; obstacle arcs are certified)."""
        body = await service.body(request)
        data = work.parse_json(body)
        if work.arcs_need_worker(data):
            return _json(await service.in_worker("arcs", body))
        return _json(work.arcs(data, service.limits))

    @app.post(
        "/v1/resolve",
        response_model=ResolutionBody,
        responses=_errors(401, 413, 422, 503, 504),
        openapi_extra=_body_doc("ProblemSpec"),
        tags=["resolve"],
    )
    async def resolve(request: Request) -> Response:
        """Resolve a problem document (the problem file's schema as JSON). Infeasible and too
        fast are answers (200 with their status), not errors."""
        return _json(await service.in_worker("resolve", await service.body(request)))

    @app.post(
        "/v1/jobs",
        status_code=202,
        response_model=JobAccepted,
        responses=_errors(401, 413, 422, 503),
        openapi_extra=_body_doc("ProblemSpec"),
        tags=["jobs"],
    )
    async def submit(request: Request) -> Response:
        """Accept a problem document as a durable job (stored before the answer); 202 with its
        id. Poll ``GET /v1/jobs/{id}``."""
        runner = service.runner
        if runner.queued >= service.limits.job_queue:
            raise ApiError(
                503, "busy", f"{runner.queued} jobs are queued", {"Retry-After": str(RETRY_AFTER)}
            )
        body = await service.body(request)
        data = work.parse_json(body)
        # Validated before it is accepted, in a thread: a large document takes a while.
        await asyncio.to_thread(work.validate_problem, data, service.limits)
        job = runner.submit(body)
        url = f"/v1/jobs/{job}"
        return _json({"id": job, "state": "queued", "url": url}, 202, {"Location": url})

    @app.get(
        "/v1/jobs/{job_id}", response_model=JobBody, responses=_errors(401, 404, 422), tags=["jobs"]
    )
    async def job(job_id: JobId) -> Response:
        """A job's state, progress and, when done, its resolution."""
        row = service.store.get(job_id)
        if row is None:
            raise ApiError(404, "not_found", f"no job {job_id!r}")
        return _json(service.job_body(row))

    @app.delete(
        "/v1/jobs/{job_id}",
        response_model=JobBody,
        responses=_errors(401, 404, 409, 422),
        tags=["jobs"],
    )
    async def cancel(job_id: JobId) -> Response:
        """Cancel a queued or running job (a running one's worker is replaced)."""
        row = service.store.get(job_id)
        if row is None:
            raise ApiError(404, "not_found", f"no job {job_id!r}")
        if row["state"] in FINAL and row["state"] != "cancelled":
            raise ApiError(409, "conflict", f"job {job_id!r} is already {row['state']}")
        service.runner.cancel(job_id)
        return _json(service.job_body(service.store.get(job_id)))

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            from fastapi.openapi.utils import get_openapi

            schema = get_openapi(
                title=app.title,
                version=app.version,
                description=app.description,
                routes=app.routes,
            )
            defs = request_schemas(service.limits)
            components = schema.setdefault("components", {}).setdefault("schemas", {})
            for name, sub in defs.items():
                if name in components and components[name] != sub:
                    raise RuntimeError(f"two OpenAPI schemas are named {name!r}")
                components[name] = sub
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi
    return app


def run(args: argparse.Namespace) -> int:
    """``resolver serve``: run the service until interrupted; the exit code."""
    import uvicorn

    settings = settings_from_args(args)

    def available(module: str) -> bool:
        try:
            __import__(module)
        except ImportError:
            return False
        return True

    config = uvicorn.Config(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        loop="uvloop" if available("uvloop") else "asyncio",
        http="httptools" if available("httptools") else "h11",
        log_level="warning",
        access_log=False,
    )
    uvicorn.Server(config).run()
    return 0
