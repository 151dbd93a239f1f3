"""A pure-ASGI fast path for the service's hottest endpoints (health and IK).

FastAPI's routing, dependency and response machinery costs several times the microseconds an
IK takes. This middleware answers the listed ``(method, path)`` pairs itself, with the same
body limit, the same handlers and the same error bodies as the FastAPI routes (which stay in
place and describe these endpoints in the OpenAPI document). Everything else passes through.
"""

from __future__ import annotations

from collections.abc import Callable

import orjson

import resolver as rs

Handler = Callable[[bytes], bytes]


def _error(kind: str, detail: object) -> bytes:
    return orjson.dumps({"error": kind, "detail": detail})


class FastPath:
    """ASGI middleware answering ``routes`` directly.

    Args:
        app: the application behind it.
        routes: ``{(method, path): handler}``; a handler takes the body and returns the JSON
            answer, raising :class:`resolver.ProblemError` for a bad body (422).
        max_body: body size limit in bytes (413 above it).
    """

    def __init__(self, app, routes: dict[tuple[str, str], Handler], max_body: int) -> None:
        self.app = app
        self.routes = routes
        self.max_body = max_body

    async def __call__(self, scope, receive, send) -> None:
        handler = None
        if scope["type"] == "http":
            handler = self.routes.get((scope["method"], scope["path"]))
        if handler is None:
            await self.app(scope, receive, send)
            return
        status, body = await self._answer(handler, scope, receive)
        await send(
            {
                "type": "http.response.start",
                "status": status,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})

    async def _answer(self, handler: Handler, scope, receive) -> tuple[int, bytes]:
        limit = self.max_body
        for name, value in scope["headers"]:
            if name == b"content-length" and value.isdigit() and int(value) > limit:
                detail = f"the body has {int(value)} bytes, the limit is {limit}"
                return 413, _error("too_large", detail)
        chunks, size, more = [], 0, True
        while more:
            message = await receive()
            if message["type"] == "http.disconnect":
                return 400, _error("invalid_input", "the client went away")
            chunk = message.get("body", b"")
            size += len(chunk)
            if size > limit:
                return 413, _error("too_large", f"the body exceeds the limit of {limit} bytes")
            chunks.append(chunk)
            more = message.get("more_body", False)
        try:
            return 200, handler(b"".join(chunks))
        except rs.ProblemError as exc:
            detail = [{"path": p, "message": m} for p, m in exc.errors]
            return 422, _error("invalid_input", detail)
        except Exception as exc:  # a bug: the same body shape as every other error
            return 500, _error("internal", f"{type(exc).__name__}: {exc}")
