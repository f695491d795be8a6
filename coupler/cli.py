"""`fsi`: the command line of fsi-cosim (docs/design.md §5).

    fsi run CASE [--set k=v]... [--output DIR] [--restart DIR] [--force]   the coupled MPMD run
    fsi validate CASE [--set k=v]...              check the case, run nothing
    fsi launch CASE [--set k=v]... [--output DIR] print the mpiexec and srun --multi-prog commands
    fsi modes CASE [--output DIR]                 eigen-analysis of the structure in vacuum
    fsi modes CASE --wet [--set k=v]... [--output DIR]   wet modes with the fluid's added-mass operator
    fsi postprocess DIR [--compare DIR2 ...]      FRF, identified frequencies and damping, plots
    fsi surface CASE -o FILE.stl                  the immersed surface generated from the structure

Exit codes: 0 success, 2 invalid input (the message names file, line and key), 1 the run failed,
128 + N `fsi run` or `fsi modes --wet` stopped by signal N (SIGINT, SIGTERM, SIGHUP).
"""
from __future__ import annotations

import argparse
import os
import re
import shlex
import signal
import sys
from pathlib import Path

from coupler.case import CaseError, load_case

EXIT_OK, EXIT_FAILED, EXIT_INPUT = 0, 1, 2
EXIT_CODES = ("exit codes: 0 success, 2 invalid input (the message names file, line and key; no output is "
              "written), 1 the run failed (the message names the process and the reason), 128+N interrupted "
              "by signal N")
EXAMPLES = {
    "run": "fsi run cases/spool_pluck.yaml --set time.end=2.0 --output results/short",
    "validate": "fsi validate cases/spool_pluck.yaml --set coupling.max_iterations=30",
    "launch": "fsi launch cases/spool_pluck_navier_stokes.yaml --output /scratch/spool",
    "modes": "fsi modes cases/spool_pluck.yaml --output results/modes",
    "postprocess": "fsi postprocess results/spool_pluck --compare results/spool_pluck_strip",
    "surface": "fsi surface cases/spool_pluck_navier_stokes.yaml -o spool.stl",
}


class UsageError(Exception):
    """A user's mistake found by a command (exit 2 with the message, no traceback)."""


def version() -> str:
    from importlib.metadata import PackageNotFoundError, version as package_version

    try:
        return package_version("fsi-cosim")
    except PackageNotFoundError:
        return "unknown (not installed: run `make bootstrap`)"


def _epilog(command: str | None) -> str:
    example = f"example:\n  {EXAMPLES[command]}\n\n" if command else \
        "examples:\n" + "".join(f"  {e}\n" for e in EXAMPLES.values()) + "\n"
    return example + EXIT_CODES


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not a positive number")
    return value


def _case_arguments(p, output=True):
    p.add_argument("case", help="YAML case file")
    p.add_argument("--set", action="append", default=[], dest="overrides", metavar="KEY.PATH=VALUE",
                   help="override a case key (validated like the file); repeatable")
    if output:
        p.add_argument("--output", help="results folder (default: the case's output.dir)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fsi", description="fsi-cosim: partitioned fluid-structure "
                                     "co-simulation (coupler + fluid + structure processes over MPI)",
                                     epilog=_epilog(None), formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"fsi (fsi-cosim) {version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="run the coupled case (MPMD)")
    _case_arguments(p)
    p.add_argument("--restart", metavar="DIR", help="continue from a checkpoint folder, or from the latest "
                   "checkpoint of a results folder (output.checkpoint_interval writes them)")
    p.add_argument("--force", action="store_true", help="run into a folder holding another run's results: "
                   "empty it first")
    _case_arguments(sub.add_parser("validate", help="check a case file"), output=False)
    _case_arguments(sub.add_parser("launch", help="print the MPMD command for clusters"))
    p = sub.add_parser("modes", help="structure eigen-analysis in vacuum, or in the case's fluid (--wet)")
    _case_arguments(p)
    p.add_argument("--wet", action="store_true", help="wet modes: subspace iteration with the fluid's "
                   "added-mass operator, an MPMD job of the case's three roles (writes wet_modes.json, "
                   "wet_modes.vtu, wet_modes.png)")
    p = sub.add_parser("postprocess", help="pluck-test analysis of a results folder")
    p.add_argument("results", help="results folder of a run")
    p.add_argument("--compare", action="append", default=[],
                   help="results folder of a second run (e.g. strip theory) for the table, or wet_modes.json "
                        "(or its folder) of `fsi modes --wet` for a wet eigen-analysis column group; repeat it "
                        "for several (the seed's Table 3: DNV strip theory and Navier-Stokes wet modes)")
    p.add_argument("--band", type=_positive, metavar="HZ", help="analyse modes below this frequency only [Hz]")
    p.add_argument("--method", choices=["era", "lsce"], default="era",
                   help="candidate pole finder before the maximum-likelihood fit (default era)")
    p = sub.add_parser("surface", help="write the immersed surface generated from the structure as STL")
    _case_arguments(p, output=False)
    p.add_argument("-o", "--output", required=True, help="STL file to write")
    p.add_argument("--spacing", type=_positive, help="grid spacing h [m] the surface is made for (default: the "
                   "fluid's finest level, or min(outer diameter)/16 without a fluid grid)")
    for name, p in sub.choices.items():      # every command's --help ends with an example and the exit codes
        p.epilog, p.formatter_class = _epilog(name), argparse.RawDescriptionHelpFormatter
    return parser


def _input_error(exc) -> int:
    print(f"fsi: invalid input: {exc}", file=sys.stderr)
    return EXIT_INPUT


def cmd_validate(args) -> int:
    case = load_case(args.case, args.overrides)
    steps = int(round(case["time"]["end"] / case["time"]["dt"]))
    print(f"ok: {case.path}: case {case['case']!r}, fluid {case['fluid']['solver']} "
          f"({case['fluid']['ranks']} rank(s)), structure {case['structure']['solver']}, {steps} steps of "
          f"{case['time']['dt']:g} s, coupling {case['coupling']['scheme']}/"
          f"{case['coupling']['acceleration']['method']}")
    return EXIT_OK


def cmd_launch(args) -> int:
    from coupler import launcher

    case = load_case(args.case, args.overrides)
    results = case.results_dir(args.output)
    try:
        mpi = launcher.detect_mpi()
    except FileNotFoundError:
        mpi = launcher.MPIInfo("openmpi", "mpiexec", "")
    cmd = launcher.mpiexec_command(case, case.path, results, args.overrides, mpi, for_cluster=True)
    srun, conf = launcher.srun_multiprog(case, case.path, results, args.overrides)
    print("# mpiexec (MPMD), from the folder you run in:")
    print(shlex.join(cmd))
    print("\n# Slurm: save the next three lines as fsi-multiprog.conf, then run the srun line")
    print(conf, end="")
    print(srun)
    return EXIT_OK


def write_convergence_plot(results: Path) -> None:
    """convergence.png with the results (also of a failed run: its history keeps the completed steps; an
    interrupted run's by `fsi postprocess` or when it is resumed to the end)."""
    if not (results / "history.h5").is_file():
        return
    from postprocess.plots import plot_convergence

    try:
        plot_convergence(results)
    except (OSError, KeyError, ValueError) as exc:          # a plot must not turn a run into a failure
        print(f"fsi: warning: {results / 'convergence.png'} not written: {exc}", file=sys.stderr)


def cmd_run(args) -> int:
    from coupler import launcher
    from coupler import results as folder

    case = load_case(args.case, args.overrides)
    results = case.results_dir(args.output)
    coupler_args, restart_folder = [], None
    if args.restart:
        from coupler import checkpoints

        # the same checks the coupler makes, before anything is launched or changed
        restart_folder, _, notes = checkpoints.select(args.restart, case)
        for note in notes:
            print(note, file=sys.stderr, flush=True)
        coupler_args = ["--restart", str(restart_folder)]
    try:
        mpi = launcher.detect_mpi()
    except FileNotFoundError as exc:
        print(f"fsi: {exc}", file=sys.stderr)
        return EXIT_FAILED
    cmd = launcher.mpiexec_command(case, case.path, results, args.overrides, mpi, coupler_args=coupler_args)
    folder.make_folder(results)
    lock = folder.RunLock(results).acquire(case["case"])
    try:
        for note in folder.claim(results, case, args.force, restart_folder):
            print(note, flush=True)
        _clear_previous_run(results, fresh=not args.restart)
        env = {folder.LOCK_ENV: str(os.getpid())}
        if sys.stdout.isatty():
            env["FSI_PROGRESS_INTERVAL"] = "0.25"
        print(f"fsi: {case['case']}: {sum(launcher.rank_counts(case).values())} processes "
              f"({mpi.flavour}), results in {results}", flush=True)
        interruption = launcher.Interruption()
        code, tail = launcher.run_mpmd(cmd, case["coupling"]["stop_timeout_s"], env, interruption)
        summary = launcher.conclude_summary(results, code, tail, interruption)
        if summary["status"] != "interrupted":
            # not after a stop signal: the plot (matplotlib) took 2-3 s of the 5 s a stop may take; the
            # resumed run, or `fsi postprocess`, writes it
            write_convergence_plot(results)
        return _report_run(case, results, summary, code, interruption)   # the postprocess under the lock too
    finally:
        lock.release()


def _report_run(case, results: Path, summary: dict, code: int, interruption) -> int:
    if summary["status"] == "interrupted":
        print(f"fsi: {case['case']} interrupted by {summary.get('signal', interruption.name)} after "
              f"{summary['steps']} steps (t = {summary['time_end']:.6g} s)"
              + (f"; final checkpoint {summary['final_checkpoint']}" if summary.get("final_checkpoint") else ""),
              file=sys.stderr)
        return 128 + (interruption.signum or signal.SIGTERM)
    if summary["status"] != "completed":
        print(f"fsi: {case['case']} failed: {summary.get('error')}", file=sys.stderr)
        return EXIT_INPUT if EXIT_INPUT in (code, summary.get("exit_code")) else EXIT_FAILED
    c = summary["coupling"]
    print(f"fsi: {case['case']} completed: {summary['steps']} steps to t = {summary['time_end']:.6g} s in "
          f"{summary['wall_time_s']:.1f} s; coupling iterations mean {c['iterations_mean']:.2f}, "
          f"max {c['iterations_max']}, non-converged steps {c['nonconverged_steps']}")
    if case["output"]["postprocess"]:
        try:
            return cmd_postprocess(argparse.Namespace(results=str(results), compare=None))
        except OSError as exc:
            error = f"the postprocess failed writing into {results}: {exc.strerror or exc}"
            print(f"fsi: {case['case']}: the run completed, {error}", file=sys.stderr)
            from coupler.runner import write_json_atomic

            try:
                write_json_atomic(results / "summary.json", {**summary, "postprocess_error": error})
            except OSError:
                pass
            return EXIT_FAILED
    return EXIT_OK


def _clear_previous_run(results: Path, fresh: bool) -> None:
    """The summary of a previous run goes (this run writes its own); a fresh run also drops the previous
    run's checkpoints, which belong to the history it replaces."""
    try:
        (results / "summary.json").unlink(missing_ok=True)
        if fresh and (results / "checkpoints").is_dir():
            import shutil

            shutil.rmtree(results / "checkpoints")
            print(f"fsi: removed {results / 'checkpoints'} of the previous run (this run replaces its history)",
                  flush=True)
    except OSError as exc:
        raise CaseError(f"--output {results}: cannot clear the previous run's files ({exc.strerror or exc})") from None


def cmd_wet_modes(args) -> int:
    """`fsi modes CASE --wet`: the MPMD job of coupler/wet_modes_run.py."""
    from coupler import launcher
    from coupler.case import CaseInputError
    from coupler.wet_modes import check_wet_modes_case

    case = load_case(args.case, args.overrides)
    try:
        check_wet_modes_case(case)
    except CaseInputError as exc:
        raise case.input_error(exc) from None
    output = case.results_dir(args.output)
    try:
        mpi = launcher.detect_mpi()
    except FileNotFoundError as exc:
        print(f"fsi: {exc}", file=sys.stderr)
        return EXIT_FAILED
    from coupler import results as folder

    cmd = launcher.mpiexec_command(case, case.path, output, args.overrides, mpi, coupler_args=["--wet-modes"])
    folder.make_folder(output)
    lock = folder.RunLock(output).acquire(case["case"], "fsi modes --wet")     # before anything is touched
    try:
        for name in ("wet_modes.json", "wet_modes.vtu", "wet_modes.png"):    # never leave a stale result
            (output / name).unlink(missing_ok=True)
        print(f"fsi: {case['case']}: wet modes with fluid {case['fluid']['solver']} "
              f"({case['fluid']['ranks']} rank(s)), results in {output}", flush=True)
        interruption = launcher.Interruption()
        code, tail = launcher.run_mpmd(cmd, case["coupling"]["stop_timeout_s"], {folder.LOCK_ENV: str(os.getpid())},
                                       interruption)
    finally:
        lock.release()
    # the coupler's own account ("fsi: wet modes interrupted by SIGTERM after 2 subspace iterations"), also
    # when the signal went to mpiexec or the coupler rather than to `fsi`
    said = [m for line in tail if (m := re.search(r"wet modes interrupted by (SIG[A-Z]+) after (\d+)", line))]
    signame = interruption.name or (said[-1].group(1) if said else None)
    if signame and not (code == 0 and (output / "wet_modes.json").exists()):      # else it completed first
        iterations = said[-1].group(2) if said else "0"
        print(f"fsi: {case['case']}: wet modes interrupted by {signame} after {iterations} subspace iteration(s); "
              f"no wet_modes files written", file=sys.stderr)
        return 128 + int(signal.Signals[signame])
    if code != 0 or not (output / "wet_modes.json").exists():
        reason = next((line for line in reversed(tail) if "wet modes failed" in line), None)
        print(f"fsi: {case['case']}: wet modes failed: {reason or launcher.describe_abnormal_end(tail)}",
              file=sys.stderr)
        return EXIT_INPUT if code == EXIT_INPUT else EXIT_FAILED
    return EXIT_OK


def cmd_modes(args) -> int:
    from coupler.solver_api import SolverContext

    if getattr(args, "wet", False):
        return cmd_wet_modes(args)
    case = load_case(args.case, args.overrides)
    if case["structure"]["solver"] != "timoshenko":
        print(f"fsi: invalid input: {case.path}: structure.solver: `fsi modes` needs the timoshenko solver, "
              f"the case has {case['structure']['solver']!r}", file=sys.stderr)
        return EXIT_INPUT
    from structure_solver.timoshenko.modes import run_modes

    output = Path(args.output) if args.output else case.results_dir()
    output.mkdir(parents=True, exist_ok=True)
    run_modes(SolverContext(case.data, case.dir, output), output)
    return EXIT_OK


def cmd_postprocess(args) -> int:
    results = Path(args.results)
    if not (results / "history.h5").exists():
        print(f"fsi: invalid input: {results}: no history.h5 here (not a results folder of `fsi run`)",
              file=sys.stderr)
        return EXIT_INPUT
    given = getattr(args, "compare", None) or []
    given = [given] if isinstance(given, str) else list(given)
    compare, wet = None, []
    from postprocess.report import load_wet_modes

    for item in given:
        if load_wet_modes(item) is not None:     # wet modes: a wet eigen-analysis column group
            wet.append(Path(item))
        elif (Path(item) / "history.h5").exists():
            if compare is not None:
                print(f"fsi: invalid input: --compare {item}: a second results folder (only one run can be "
                      f"compared; wet_modes.json may be given several times)", file=sys.stderr)
                return EXIT_INPUT
            compare = item
        else:
            print(f"fsi: invalid input: --compare {item}: neither a results folder (no history.h5 there) "
                  f"nor wet modes (no wet_modes.json)", file=sys.stderr)
            return EXIT_INPUT
    wet = wet or None
    import postprocess
    from postprocess.records import NothingToAnalyse

    try:
        out = postprocess.run(results, compare=Path(compare) if compare else None, wet=wet,
                              method=getattr(args, "method", "era"), band_hz=getattr(args, "band", None))
    except NothingToAnalyse as exc:
        raise UsageError(f"{exc}: `fsi postprocess` analyses probe displacements (a pluck test)") from None
    write_convergence_plot(results)
    table = out.get("table") if isinstance(out, dict) else None
    if table:
        print(table)
    return EXIT_OK


def cmd_surface(args) -> int:
    from coupler import registry
    from coupler.solver_api import SolverContext
    from fluid_solver.immersed_boundary.case_setup import surface_for_case
    from fluid_solver.immersed_boundary.stl import write_stl

    case = load_case(args.case, args.overrides)
    if not Path(args.output).resolve().parent.is_dir():
        raise UsageError(f"-o {args.output}: no folder {Path(args.output).parent} to write it in")
    # results_dir None: the structure is built as a library only for its interface and writes nothing
    context = SolverContext(case.data, case.dir, None)
    structure = registry.solver_factory("structure", case["structure"]["solver"])(context)
    interface = structure.interface()
    if interface.n_nodes == 0:
        print(f"fsi: invalid input: {case.path}: structure.solver: {case['structure']['solver']!r} has no "
              f"body to make a surface of", file=sys.stderr)
        return EXIT_INPUT
    surface = surface_for_case(case["fluid"], interface, case.dir, grid_spacing=args.spacing)
    write_stl(surface, args.output)
    print(f"fsi: wrote {args.output}: {surface.n_points} Lagrangian points, area {surface.total_area:.6g} m2")
    return EXIT_OK


COMMANDS = {"run": cmd_run, "validate": cmd_validate, "launch": cmd_launch, "modes": cmd_modes,
            "postprocess": cmd_postprocess, "surface": cmd_surface}


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except (CaseError, UsageError) as exc:
        return _input_error(exc)
    except OSError as exc:             # a path the user gave that cannot be read or written
        return _input_error(f"{exc.filename or ''}: {exc.strerror or exc}" if exc.filename else exc)
    except KeyboardInterrupt:
        print("fsi: interrupted", file=sys.stderr)
        return EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())
