"""The `gplc` command line (SPEC 6). Exit status: 0 success, 2 bad input, 1 anything else."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .analysis import select
from .results import BACKENDS
from .scenario import ScenarioError, formulation_name, load_scenario

BAD_INPUT, FAILURE = 2, 1


class BadInput(Exception):
    """Raised for anything the user gave that cannot be used; becomes exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's own usage errors are bad input too
        self.print_usage(sys.stderr)
        raise BadInput(f"{self.prog}: {message}")


def _formulation(value: str) -> str:
    try:
        return formulation_name(value)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _positive(value: str) -> float:
    try:
        x = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {value!r}") from None
    if not (x > 0 and x < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {value!r}")
    return x


def _default_out(scenario, backend: str) -> Path:
    return Path(f"{scenario.name}_{scenario.formulation}_{backend}.h5")


def cmd_simulate(args) -> int:
    from .run import run_scenario
    scenario = load_scenario(args.scenario, args.formulation, args.set or ())
    out = Path(args.out) if args.out else _default_out(scenario, args.backend)
    if out.exists() and not args.force:
        raise BadInput(f"{out}: exists; pass --force to overwrite it")
    start = time.perf_counter()
    run_scenario(scenario, out, args.backend, force=args.force, progress=sys.stderr.isatty())
    print(f"{out}: {scenario.name}, {scenario.formulation}, {scenario.n_agents} agents, "
          f"{scenario.n_steps} steps, backend {args.backend}, {time.perf_counter() - start:.2f} s")
    return 0


def cmd_build(args) -> int:
    from .fmu.products import build_for_scenario
    scenario = load_scenario(args.scenario, args.formulation, args.set or ())
    start = time.perf_counter()
    path = build_for_scenario(scenario, args.kind, Path(args.out), force=args.force)
    print(f"{path}: {args.kind} FMU of {scenario.name} ({scenario.formulation}, {scenario.n_agents} agents), "
          f"built in {time.perf_counter() - start:.2f} s")
    return 0


def cmd_analyze(args) -> int:
    try:
        sel = select(args.formulation, args.zeta, args.speed, args.buffer, args.min_distance)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    if args.json:
        print(json.dumps(sel.as_dict()))
    else:
        print(f"formulation   {sel.formulation}\nzeta          {sel.zeta:g}\n"
              f"speed V       {sel.speed:g} m/s (closing speed {2 * sel.speed:g} m/s)\n"
              f"buffer r      {sel.buffer:g} m (d = {2 * sel.buffer:g} m)\n"
              f"F(zeta)       {sel.overshoot_factor:.6f}\n"
              f"omega_crit    {sel.omega_crit:.6f} rad/s  (minimum distance 0)\n"
              f"omega_min     {sel.omega_min:.6f} rad/s  (minimum distance {sel.min_distance:g} m)")
    return 0


def cmd_paper(args) -> int:
    from .paper import DEFAULT_BACKEND, reproduce
    try:
        reproduce(Path(args.out), quick=args.quick, backend=args.backend or DEFAULT_BACKEND, force=args.force)
    except FileNotFoundError as exc:
        raise BadInput(str(exc)) from None
    return 0


def cmd_plot(args) -> int:
    from .results import read_run
    runs = []
    for path in args.runs:
        try:
            runs.append(read_run(path))
        except FileNotFoundError:
            raise BadInput(f"{path}: no such file") from None
        except ValueError as exc:  # read_run's message already names the file
            raise BadInput(str(exc)) from None
    from .plots import runs_figure
    print(runs_figure(runs, Path(args.out)))
    return 0


def parser() -> argparse.ArgumentParser:
    p = _Parser(prog="gplc", description="Constraint-defined control of multi-agent robots (GPLC).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    s = sub.add_parser("simulate", help="simulate a scenario into an HDF5 result file")
    s.add_argument("scenario", help="scenario file (TOML)")
    s.add_argument("--formulation", type=_formulation, help="override the scenario's formulation (name or 1-4)")
    s.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario key (repeatable)")
    s.add_argument("--backend", choices=BACKENDS, default="python")
    s.add_argument("--out", help="result file (default: NAME_FORMULATION_BACKEND.h5)")
    s.add_argument("--force", action="store_true", help="overwrite an existing result file")
    s.set_defaults(func=cmd_simulate)

    b = sub.add_parser("build", help="build an FMU (FMI 2.0) of a scenario's control law")
    b.add_argument("scenario", help="scenario file (TOML); its values become the FMU's defaults")
    b.add_argument("--formulation", type=_formulation, help="override the scenario's formulation (name or 1-4)")
    b.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a scenario key (repeatable)")
    b.add_argument("--kind", choices=("cs", "me", "controller", "plant"), default="cs",
                   help="cs: closed loop for co-simulation (default); me: model exchange; "
                        "controller: the law alone; plant: double-integrator agents with force inputs")
    b.add_argument("--out", default=".", help="output folder (default: current folder)")
    b.add_argument("--force", action="store_true", help="overwrite an existing FMU")
    b.set_defaults(func=cmd_build)

    a = sub.add_parser("analyze", help="analytic omega_crit and omega_min for a head-on pair (eq. 24-26)")
    a.add_argument("--formulation", type=_formulation, required=True)
    a.add_argument("--zeta", type=_positive, required=True)
    a.add_argument("--speed", type=_positive, default=10.0, help="per-robot speed V [m/s] (closing speed 2V)")
    a.add_argument("--buffer", type=_positive, default=6.0, help="buffer r [m] (d = 2r)")
    a.add_argument("--min-distance", type=float, default=None, help="minimum distance D [m] (default r)")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=cmd_analyze)

    r = sub.add_parser("paper", help="reproduce Section 4 of the paper: runs, figures, GIFs, parameter map, report")
    r.add_argument("--out", default="results/paper", help="output folder (default: results/paper)")
    r.add_argument("--quick", action="store_true", help="small parameter map and short GIFs (for tests)")
    r.add_argument("--backend", choices=("python", "fmu-cs"), default=None,
                   help="simulation backend (default: gplc_sym.paper.DEFAULT_BACKEND)")
    r.add_argument("--force", action="store_true", help="overwrite the files of an earlier reproduction")
    r.set_defaults(func=cmd_paper)

    g = sub.add_parser("plot", help="plot trajectories, energy and control forces of run files")
    g.add_argument("runs", nargs="+", metavar="RUN.h5", help="result files (HDF5)")
    g.add_argument("--out", required=True, metavar="FIGURE.png", help="figure file to write")
    g.set_defaults(func=cmd_plot)
    return p


def main(argv: list[str] | None = None) -> int:
    try:
        args = parser().parse_args(argv)
        return args.func(args)
    except (BadInput, ScenarioError, FileExistsError) as exc:  # FileExistsError: ours, on user files
        print(f"gplc: error: {exc}", file=sys.stderr)
        return BAD_INPUT
    except KeyboardInterrupt:
        print("gplc: interrupted", file=sys.stderr)
        return FAILURE
    except Exception as exc:  # anything else is our failure, not the user's
        print(f"gplc: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return FAILURE


if __name__ == "__main__":
    sys.exit(main())
