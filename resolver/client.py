"""A Python client of the ``resolver serve`` HTTP service.

>>> client = Client("http://127.0.0.1:8000", token=None)        # doctest: +SKIP
>>> Q = client.ik(T, alpha=0.3)                                 # (8, 7), as Arm.ik_all
>>> res = client.resolve("problems/fig8_wrist_vertical.yaml")   # a resolver.Resolution
>>> res = client.resolve(document, wait=True, progress=print)   # as a durable job

It returns the library's own objects where they carry over: IK solutions as arrays, arcs as
:class:`resolver.ArcSet`, resolutions as :class:`resolver.Resolution` (without the feasibility
map and the exact check's violation details, which stay on the server). Errors are
:class:`resolver.ResolverError` subclasses: :class:`resolver.ProblemError` (422, with every
field at fault) and :class:`ServiceError` for the other error responses. Needs ``httpx`` (the
``service`` extra).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import httpx
import numpy as np

import resolver as rs

from .problem.yaml_loader import parse_json as _parse_json
from .problem.yaml_loader import parse_yaml as _parse_yaml

RETRIES = 3
"""How often a 503 (queue full) is retried, after the server's Retry-After."""


class ServiceError(rs.ResolverError):
    """An error response other than 422.

    Attributes:
        status: the HTTP status code.
        kind: the body's ``error`` (``unauthorized``, ``too_large``, ``busy``, ``timeout``,
            ``not_found``, ``conflict``, ``internal``...).
        detail: the body's ``detail``.
    """

    def __init__(self, status: int, kind: str, detail: Any) -> None:
        super().__init__(f"HTTP {status} {kind}: {detail}")
        self.status, self.kind, self.detail = status, kind, detail


def _pose(T: Any) -> dict[str, Any]:
    M = np.asarray(T, dtype=float)
    if M.shape != (4, 4):
        raise rs.InvalidInput(f"T: expected a 4×4 pose, got shape {M.shape}")
    return {"matrix": M.tolist()}


def _arm(arm: str | Mapping[str, Any] | None) -> dict[str, Any]:
    if arm is None:
        return {"preset": "iiwa14"}
    if isinstance(arm, str):
        return {"preset": arm}
    if isinstance(arm, Mapping):
        return dict(arm)
    raise rs.InvalidInput(
        f"arm: expected a preset name or a problem file's arm section (a dict), got {arm!r}"
    )


def _config(cfg: rs.Config | int | None) -> int | None:
    if cfg is None:
        return None
    return cfg.index if isinstance(cfg, rs.Config) else int(cfg)


def _array(values: Any) -> np.ndarray:
    return np.array(values, dtype=float)  # null becomes NaN


def problem_document(problem: str | Path | Mapping[str, Any]) -> dict[str, Any]:
    """A problem as the service takes it: a dict is used as it is; a file (YAML or JSON) is
    read here, and a CSV task is read here too and sent as ``task.waypoints`` (the server reads
    no files).

    Raises:
        ProblemError: the file is missing or invalid.
    """
    if isinstance(problem, Mapping):
        return dict(problem)
    path = Path(problem)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise rs.ProblemError([("(file)", f"cannot read {path}: {exc}")], path) from None
    data = _parse_json(text, path) if path.suffix.lower() == ".json" else _parse_yaml(text, path)
    if isinstance(data, dict) and isinstance(data.get("task"), dict) and "csv" in data["task"]:
        built = rs.load_problem(path)
        data = dict(data)
        data["task"] = {
            "waypoints": [
                {"matrix": T.tolist(), "t": float(t)}
                for T, t in zip(built.poses, built.times, strict=True)
            ]
        }
    return data


def resolution_from_body(body: Mapping[str, Any]) -> rs.Resolution:
    """The :class:`resolver.Resolution` of a ``/v1/resolve`` body (``feasibility`` None and
    ``violations`` left at their defaults: they stay on the server)."""
    q = _array(body["q"])
    clearance = _array(body["clearance"])
    # JSON has no infinity: the server writes inf (no obstacle to measure) as null.
    solved = np.isfinite(q).all(axis=1) if q.ndim == 2 else np.zeros(0, bool)
    clearance = np.where(np.isnan(clearance) & solved, math.inf, clearance)
    cfg = body.get("config")
    return rs.Resolution(
        ok=bool(body["ok"]),
        status=rs.Status(body["status"]),
        q=q,
        qd=_array(body["qd"]),
        qdd=_array(body["qdd"]),
        t=_array(body["t"]),
        alpha=_array(body["alpha"]),
        elbow=_array(body["elbow"]),
        config=None if cfg is None else rs.Config(cfg["shoulder"], cfg["elbow"], cfg["wrist"]),
        clearance=clearance,
        joint_margin=_array(body["joint_margin"]),
        feasibility=None,
        report=body["report"],
        iterations=int(body["iterations"]),
        timings={k: (math.nan if v is None else float(v)) for k, v in body["timings"].items()},
        cost=math.nan if body["cost"] is None else float(body["cost"]),
        stretch=tuple((s["first"], s["last"], s["factor"]) for s in body["stretch"]),
        solver_status=body["solver_status"],
    )


class Client:
    """A connection to a ``resolver serve`` service.

    Args:
        url: the service's base URL, e.g. ``http://127.0.0.1:8000``.
        token: the bearer token when the server runs with ``--token``.
        timeout: s to wait for one response.
    """

    def __init__(self, url: str, token: str | None = None, timeout: float = 300.0) -> None:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self._http = httpx.Client(base_url=url.rstrip("/"), headers=headers, timeout=timeout)

    def close(self) -> None:
        """Close the connection."""
        self._http.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def request(self, method: str, path: str, body: Any = None) -> Any:
        """One request; the decoded JSON answer. A 503 is retried up to :data:`RETRIES` times.

        Raises:
            ProblemError: 422, with the server's field paths and messages.
            ServiceError: any other error status.
        """
        for attempt in range(RETRIES + 1):
            response = self._http.request(method, path, json=body)
            if response.status_code != 503 or attempt == RETRIES:
                break
            time.sleep(float(response.headers.get("Retry-After", "1")))
        if response.status_code < 400:
            return response.json()
        try:
            error = response.json()
            kind, detail = error["error"], error["detail"]
        except (ValueError, KeyError, TypeError):
            kind, detail = "unknown", response.text
        if response.status_code == 422 and isinstance(detail, list):
            raise rs.ProblemError([(d["path"], d["message"]) for d in detail])
        raise ServiceError(response.status_code, kind, detail)

    def health(self) -> dict[str, Any]:
        """``GET /v1/health``: status, version, workers busy and free, queues."""
        return self.request("GET", "/v1/health")

    def arms(self) -> dict[str, Any]:
        """``GET /v1/arms``: the presets' parameters by name (m, rad, rad/s)."""
        return self.request("GET", "/v1/arms")["arms"]

    def ik(
        self,
        T: Any,
        alpha: float,
        config: rs.Config | int | None = None,
        arm: str | Mapping[str, Any] | None = None,
    ) -> np.ndarray:
        """IK on the server: (8, 7) rows in configuration order like :meth:`resolver.Arm.ik_all`,
        or (7,) for one ``config`` like :meth:`resolver.Arm.ik`.

        Args:
            T: 4×4 TCP pose in the base frame, m.
            alpha: redundancy angle, rad.
            config: one configuration, or None for all 8.
            arm: a preset name or a problem file's ``arm`` section (default iiwa14).

        Raises:
            Unreachable: the pose is out of reach (the server's reason).
        """
        body = {"arm": _arm(arm), "pose": _pose(T), "alpha": float(alpha)}
        if config is not None:
            body["config"] = _config(config)
        out = self.request("POST", "/v1/ik", body)
        if not out["reachable"]:
            raise rs.Unreachable(out["reason"])
        Q = _array([s["q"] for s in out["solutions"]])
        return Q[0] if config is not None else Q

    def arcs(
        self,
        T: Any,
        config: rs.Config | int | None = None,
        arm: str | Mapping[str, Any] | None = None,
        scene: list[Mapping[str, Any]] | None = None,
        joint_margin_deg: float = 0.0,
        obstacle_margin: float = 0.0,
    ) -> rs.ArcSet | list[rs.ArcSet]:
        """The feasible α on the server: one :class:`resolver.ArcSet` for ``config``, or the 8 in
        index order like :meth:`resolver.Arm.feasible_arcs_all`. ``scene`` is a problem file's
        scene list; the causes of the forbidden arcs are in ``request("POST", "/v1/arcs", ...)``.

        Raises:
            Unreachable: the pose is out of reach.
        """
        body: dict[str, Any] = {
            "arm": _arm(arm),
            "pose": _pose(T),
            "joint_margin_deg": float(joint_margin_deg),
            "obstacle_margin": float(obstacle_margin),
        }
        if config is not None:
            body["config"] = _config(config)
        if scene:
            body["scene"] = list(scene)
        out = self.request("POST", "/v1/arcs", body)
        if not out["reachable"]:
            raise rs.Unreachable(out["reason"])
        sets = [rs.ArcSet([tuple(a) for a in c["feasible"]]) for c in out["configs"]]
        return sets[0] if config is not None else sets

    def resolve(
        self,
        problem: str | Path | Mapping[str, Any],
        *,
        wait: bool = False,
        progress: Callable[[str, int, int], None] | None = None,
        poll: float = 0.2,
        timeout: float | None = None,
    ) -> rs.Resolution:
        """Resolve a problem on the server.

        Args:
            problem: a problem file (read here, see :func:`problem_document`) or document.
            wait: run it as a durable job (``POST /v1/jobs``) and poll until it finishes,
                rather than in one request (``POST /v1/resolve``, under the server's time
                limit).
            progress: with ``wait``, called with ``(stage, done, total)`` as the job reports.
            poll: s between two polls of the job.
            timeout: with ``wait``, s to wait for the job at most (None: no limit).

        Raises:
            ProblemError: the problem is invalid (every field, with its path).
            ServiceError: the job failed or was cancelled, or an error response.
            TimeoutError: ``timeout`` passed; the job keeps running on the server.
        """
        document = problem_document(problem)
        if not wait:
            return resolution_from_body(self.request("POST", "/v1/resolve", document))
        job = self.submit(document)
        deadline = math.inf if timeout is None else time.monotonic() + timeout
        last = None
        while True:
            state = self.job(job)
            step = state.get("progress")
            if progress is not None and step and step != last:
                last = step
                progress(step["stage"], step["done"], step["total"])
            if state["state"] == "done":
                return resolution_from_body(state["result"])
            if state["state"] in ("failed", "cancelled"):
                error = state.get("error") or {"error": state["state"], "detail": ""}
                raise ServiceError(
                    200, error["error"], f"job {job} {state['state']}: {error['detail']}"
                )
            if time.monotonic() > deadline:
                raise TimeoutError(f"job {job} still {state['state']} after {timeout:g} s")
            time.sleep(poll)

    def submit(self, problem: str | Path | Mapping[str, Any]) -> str:
        """Submit a problem as a durable job; its id."""
        return self.request("POST", "/v1/jobs", problem_document(problem))["id"]

    def job(self, job: str) -> dict[str, Any]:
        """``GET /v1/jobs/{job}``: state, progress, and the result body once done."""
        return self.request("GET", f"/v1/jobs/{job}")

    def cancel(self, job: str) -> dict[str, Any]:
        """Cancel a queued or running job."""
        return self.request("DELETE", f"/v1/jobs/{job}")
