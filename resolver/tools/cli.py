"""The ``resolver`` command line.

Exit codes:

- 0: success;
- 1: unreachable or infeasible (the reason is printed);
- 2: bad input (a file, a field or an argument; the message names it);
- 3: an input/output failure: an output that cannot be written (missing folder, a directory,
  no permission, disk full) or a closed pipe on stdout;
- 130: interrupted (Ctrl-C, SIGINT).

Every failure prints one line (or, for a problem file, one line per bad field) on stderr, never
a traceback. Outputs (``-o``, ``--plot``) are checked before solving, so a typo in the last one
costs no solve and leaves no partial set of files.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from collections.abc import Sequence

import numpy as np

from ..errors import Infeasible, InvalidInput, ResolverError, Unreachable
from ..model.arm import Arm
from ..model.config import Config
from ..model.pose import pose_from_quaternion
from .batch.runner import add_arguments as add_batch_arguments
from .service.limits import add_arguments as add_serve_arguments

ARMS = {"iiwa14": Arm.iiwa14, "iiwa7": Arm.iiwa7}
EXIT_OK, EXIT_INFEASIBLE, EXIT_BAD_INPUT, EXIT_IO, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
PROGRESS_FROM = 500
"""Problems with at least this many waypoints get a progress bar on stderr."""


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="resolver",
        description="Closed-form redundancy resolution for 7-DoF SRS arms (KUKA LBR iiwa).",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    ik = sub.add_parser(
        "ik",
        help="all 8 IK solutions for one pose at one redundancy angle",
        description="Print the 8 closed-form IK solutions of a TCP pose at redundancy angle α. "
        "Without a pose, a demo pose in front of the robot is used.",
    )
    ik.add_argument("--arm", choices=sorted(ARMS), default="iiwa14", help="arm preset")
    ik.add_argument(
        "--position", nargs=3, type=float, metavar=("X", "Y", "Z"), help="TCP position, m"
    )
    rot = ik.add_mutually_exclusive_group()
    rot.add_argument(
        "--rpy",
        nargs=3,
        type=float,
        metavar=("ROLL", "PITCH", "YAW"),
        help="orientation as fixed-axis roll, pitch, yaw about base x, y, z, degrees",
    )
    rot.add_argument("--quat", nargs=4, type=float, metavar="Q", help="orientation quaternion")
    ik.add_argument(
        "--order", choices=("wxyz", "xyzw"), help="the order of --quat (required with it)"
    )
    ik.add_argument(
        "--matrix", nargs=16, type=float, metavar="M", help="the 4x4 pose, row-major (m)"
    )
    ik.add_argument("--alpha", type=float, default=0.0, help="redundancy angle α, degrees")
    ik.add_argument("--json", action="store_true", help="print JSON (angles in rad)")

    solve = sub.add_parser(
        "solve",
        help="solve a problem file: a joint trajectory, its report and optional outputs",
        description="Load a problem file (YAML or JSON), resolve the redundancy along its path "
        "and print the report. Exit code 0 when solved, 1 when infeasible or unreachable, 2 "
        "for a bad file.",
    )
    solve.add_argument("problem", help="the problem file")
    solve.add_argument(
        "-o",
        "--output",
        action="append",
        default=[],
        help="write the result: .json, .csv, .npz or .ros.json (may repeat)",
    )
    solve.add_argument(
        "--plot", help="write the summary figure to this file (.png, .pdf, .svg, ...)"
    )
    solve.add_argument("--solver", choices=("osqp",), help="override the problem's solver")

    check = sub.add_parser("check", help="validate a problem file and explain its errors")
    check.add_argument("problem", help="the problem file")

    arcs = sub.add_parser("arcs", help="the feasible α at one waypoint, with their causes")
    arcs.add_argument("problem", help="the problem file")
    for command in (solve, check, arcs):
        command.add_argument(
            "--allow-data-outside",
            action="store_true",
            help="let the problem read data files (task.csv.file) outside its own folder",
        )
    arcs.add_argument("--waypoint", type=int, default=0, help="waypoint index (default 0)")

    arm = sub.add_parser(
        "arm",
        help="read an arm from a URDF: its SRS chain, or why it is not SRS",
        description="Read a URDF, find its 7-joint chain and print what the model makes of it: "
        "joints, lengths, axis signs, zero offsets, base and tool transforms, limits and "
        "speeds; or the reason it is not an SRS arm (exit code 2).",
    )
    arm.add_argument("urdf", help="the .urdf file (xacro must be expanded first)")
    arm.add_argument("--base-link", help="the chain's first link (default: the root)")
    arm.add_argument("--tip-link", help="the chain's last link (default: the single leaf)")

    serve = sub.add_parser(
        "serve",
        help="run the HTTP service (FastAPI on uvicorn; needs the 'service' extra)",
        description="Serve /v1/health, arms, ik, arcs, resolve and jobs on HTTP, with "
        "the OpenAPI schema at /openapi.json. Binds to loopback unless --host says otherwise.",
    )
    add_serve_arguments(serve)

    batch = sub.add_parser(
        "batch",
        help="solve many problem files or a path set: one output each, a summary, resumable",
        description="Solve every problem file (or every path of a template + table) on local "
        "worker processes or a Dask cluster. Exit code 0 when all are solved, 1 when some are "
        "not, 2 for a bad input.",
    )
    add_batch_arguments(batch)

    bench = sub.add_parser("bench", help="run benchmark suites and print median timings")
    bench.add_argument("suites", nargs="*", help="suites to run (default: all)")
    bench.add_argument("--quick", action="store_true", help="fewer repetitions, for a smoke test")
    bench.add_argument(
        "--compare",
        action="store_true",
        help="with the trajectory suite: compare resolve with the baselines (grid DP, "
        "pseudo-inverse, fixed and greedy α) on four problems, instead of timing it alone",
    )
    bench.add_argument(
        "--pairs", type=int, default=200, help="ik suite: (pose, seed) pairs against ssik"
    )
    bench.add_argument("--seed", type=int, default=0, help="ik suite: random seed")
    return parser


def _pose_from_args(args: argparse.Namespace) -> np.ndarray:
    if args.matrix is not None:
        if args.position or args.rpy or args.quat:
            raise InvalidInput("--matrix: give either --matrix or --position with a rotation")
        return np.array(args.matrix, dtype=float).reshape(4, 4)
    position = args.position if args.position is not None else (0.5, 0.1, 0.5)
    if args.quat is not None:
        if args.order is None:
            raise InvalidInput("--order: required with --quat, expected wxyz or xyzw")
        return pose_from_quaternion(position, args.quat, args.order)
    from scipy.spatial.transform import Rotation

    rpy = args.rpy if args.rpy is not None else (180.0, 0.0, 0.0)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy, degrees=True).as_matrix()
    T[:3, 3] = position
    return T


def _run_ik(args: argparse.Namespace) -> int:
    arm = ARMS[args.arm]()
    T = _pose_from_args(args)
    alpha = np.radians(args.alpha)
    Q = arm.ik_all(T, alpha)
    rows = []
    for i, q in enumerate(Q):
        cfg = Config.from_index(i)
        err = float(np.abs(arm.fk(q) - T).max())
        rows.append(
            {
                "index": i,
                "config": {"shoulder": cfg.shoulder, "elbow": cfg.elbow, "wrist": cfg.wrist},
                "q": q.tolist(),
                "within_limits": bool(arm.within_limits(q)),
                "fk_error": err,
            }
        )
    if args.json:
        print(json.dumps({"arm": arm.name, "pose": T.tolist(), "alpha": alpha, "solutions": rows}))
        return EXIT_OK
    p = T[:3, 3]
    print(
        f"{arm.name}: TCP at ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m, "
        f"α = {args.alpha:.3f}°   (angles in degrees)"
    )
    sign = {1: "+", -1: "-"}
    header = "idx  s e w " + "".join(f"{'q' + str(j + 1):>9}" for j in range(7))
    print(header + "   limits   FK err")
    for row in rows:
        c = row["config"]
        angles = "".join(f"{np.degrees(v):9.3f}" for v in row["q"])
        flag = "ok      " if row["within_limits"] else "VIOLATED"
        print(
            f"{row['index']:>3}  {sign[c['shoulder']]} {sign[c['elbow']]} {sign[c['wrist']]} "
            f"{angles}   {flag} {row['fk_error']:.1e}"
        )
    return EXIT_OK


def _limits(args: argparse.Namespace):
    from ..problem.limits import Limits

    return Limits(data_outside=bool(getattr(args, "allow_data_outside", False)))


def _check_outputs(args: argparse.Namespace) -> None:
    """Every output path checked before the solve: extension, folder, not a directory."""
    from .output import check_destination

    for path in args.output:
        try:
            check_destination(path)
        except InvalidInput as exc:
            raise InvalidInput(f"-o {path}: {str(exc).partition(': ')[2] or exc}") from None
    if args.plot:
        from pathlib import Path

        from matplotlib.figure import Figure

        target = Path(args.plot)
        kinds = Figure().canvas.get_supported_filetypes()
        suffix = target.suffix.lower().lstrip(".")
        if suffix not in kinds:
            raise InvalidInput(
                f"--plot: cannot tell the image format of {args.plot!r}; expected a name "
                f"ending in one of {', '.join('.' + k for k in sorted(kinds))}"
            )
        if not target.parent.is_dir():
            raise FileNotFoundError(f"--plot {args.plot}: the folder does not exist")
        if target.is_dir():
            raise IsADirectoryError(f"--plot {args.plot}: is a directory")


def _run_solve(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from ..problem.load import load_problem
    from .output import write_result

    _check_outputs(args)
    problem = load_problem(args.problem, _limits(args))
    if args.solver:
        problem = replace(problem, solver=args.solver)
    print(f"{problem.name}: {problem.description}")
    print(f"{len(problem.times)} waypoints over {problem.times[-1] - problem.times[0]:.3f} s")
    long = len(problem.times) >= PROGRESS_FROM
    res = _solve_with_progress(problem) if long else problem.solve()
    print(res.report)
    for path in args.output:
        print(f"wrote {write_result(res, path, arm=problem.arm)}")
    if args.plot:
        from .plot import summary_figure

        summary_figure(res, problem.arm, scene=problem.scene, path=args.plot)
        print(f"wrote {args.plot}")
    return EXIT_OK if res.ok else EXIT_INFEASIBLE


def _solve_with_progress(problem):
    """Solve with a rich progress bar on stderr: one bar per stage and configuration."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    columns = ("{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=Console(stderr=True), transient=False) as bar:
        tasks: dict[str, tuple[int, int]] = {}

        def report(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = (bar.add_task(stage, total=total), total)
            bar.update(tasks[stage][0], completed=done, total=total)

        res = problem.solve(progress=report)
        for task, total in tasks.values():
            bar.update(task, completed=total)  # the stages after the map report no steps
    return res


def _run_check(args: argparse.Namespace) -> int:
    from ..problem.load import load_problem

    problem = load_problem(args.problem, _limits(args))
    scene = "no obstacles" if problem.scene is None else f"{len(problem.scene)} obstacles"
    print(
        f"{args.problem}: valid — {problem.name}, {problem.arm.name}, {len(problem.times)} "
        f"waypoints over {problem.times[-1] - problem.times[0]:.3f} s, {scene}, "
        f"config {problem.config}"
    )
    return EXIT_OK


def _run_arcs(args: argparse.Namespace) -> int:

    from ..problem.load import load_problem

    problem = load_problem(args.problem, _limits(args))
    N = len(problem.poses)
    if not 0 <= args.waypoint < N:
        raise InvalidInput(f"--waypoint: expected an index in 0..{N - 1}, got {args.waypoint}")
    T = problem.poses[args.waypoint]
    arm = problem.arm
    configs = Config.all() if problem.config == "auto" else (problem.config,)
    margin = problem.options.joint_margin
    print(f"waypoint {args.waypoint} of {problem.name} (α from the arm's fixed reference)")
    obstacle = None
    if problem.scene is not None and len(problem.scene):
        obstacle = problem.scene.obstacle_arcs(arm, T, problem.options.obstacle_margin)
        if obstacle.fixed_collision:
            print(f"  obstacles: {obstacle.fixed_collision}")
        for name, forbidden in obstacle.forbidden_by.items():
            print(f"  {name} forbids {forbidden}")
    for cfg in configs:
        breakdown = arm.joint_arcs(T, cfg, margin)
        feasible = breakdown.arcs if obstacle is None else breakdown.arcs & obstacle.free
        print(f"{cfg}: feasible {feasible}")
        for j, allowed in enumerate(breakdown.per_joint):
            if not allowed.is_full:
                print(f"  joint {j + 1} forbids {~allowed}")
        if breakdown.reason:
            print(f"  {breakdown.reason}")
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``resolver`` console script; returns the exit code (see the module
    docstring)."""
    for stream in (sys.stdout, sys.stderr):
        # PYTHONIOENCODING=ascii or a C locale must not turn "α" or "—" into a traceback.
        reconfigure = getattr(stream, "reconfigure", None)
        if reconfigure is not None:
            with contextlib.suppress(ValueError, OSError):
                reconfigure(errors="backslashreplace")
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
    except KeyboardInterrupt:
        return _interrupted()
    try:
        return _dispatch(parser, args)
    except KeyboardInterrupt:
        return _interrupted()
    except BrokenPipeError:
        # The reader went away (``resolver ... | head``): nothing more can be printed there.
        _silence_stdout()
        _say("resolver: output pipe closed")
        return EXIT_IO
    except (Unreachable, Infeasible) as exc:
        _say(f"resolver: {exc}")
        return EXIT_INFEASIBLE
    except ResolverError as exc:
        _say(f"resolver: {exc}")
        return EXIT_BAD_INPUT
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        _say(f"resolver: I/O error: {where}{exc.strerror or exc}")
        return EXIT_IO
    except RecursionError:
        _say("resolver: input nested too deeply")
        return EXIT_BAD_INPUT


def _say(line: str) -> None:
    with contextlib.suppress(OSError):
        print(line, file=sys.stderr)
        sys.stderr.flush()


def _interrupted() -> int:
    _say("resolver: interrupted")
    return EXIT_INTERRUPTED


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush cannot fail again (the
    documented way out after EPIPE; the process is ending, no solver is running)."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def _dispatch(parser: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    if args.command == "ik":
        return _run_ik(args)
    if args.command == "solve":
        return _run_solve(args)
    if args.command == "check":
        return _run_check(args)
    if args.command == "arcs":
        return _run_arcs(args)
    if args.command == "arm":
        from ..model.urdf import describe, read_urdf

        print(describe(read_urdf(args.urdf, base_link=args.base_link, tip_link=args.tip_link)))
        return EXIT_OK
    if args.command == "serve":
        try:
            from .service.app import run as run_serve
        except ImportError as exc:
            raise InvalidInput(
                f"serve: needs the 'service' extra (pip install 'resolver[service]'): {exc}"
            ) from None

        return run_serve(args)
    if args.command == "batch":
        from .batch.runner import run as run_batch

        return run_batch(args)
    if args.command == "bench":
        return _run_bench(args)
    parser.error(f"unknown command {args.command!r}")
    return EXIT_BAD_INPUT


def _run_bench(args: argparse.Namespace) -> int:
    if args.suites == ["batch"]:
        from .bench_batch import run as run_bench_batch

        return run_bench_batch(quick=args.quick)
    if args.compare:
        if args.suites != ["trajectory"]:
            raise InvalidInput(
                f"--compare: expected the suite 'trajectory' alone, got {args.suites}"
            )
        from .compare import run_compare

        return run_compare(quick=args.quick)
    from .bench import run

    status = run(args.suites, quick=args.quick)
    if not args.suites or "ik" in args.suites:
        from .bench_ik import run as run_planner_queries

        print()
        status = max(status, run_planner_queries(args))
    return status


if __name__ == "__main__":
    sys.exit(main())
