"""The `rigidbench` command line: each subcommand calls one library function and prints its outcome."""

import argparse
import sys
from collections.abc import Sequence

import estimators
from estimators.checks import run_checks


def _list(args: argparse.Namespace) -> int:
    for name in estimators.names():
        estimator = estimators.get(name)
        features = "points + directions" if estimator.supports_directions else "points only"
        print(f"{name:<18} {estimator.summary}")
        print(f"{'':<18} [{features}; {estimator.origin}]")
        print(f"{'':<18} {estimator.reference}")
    return 0


def _check(args: argparse.Namespace) -> int:
    selected = args.names or estimators.names()
    failed = []
    for name in selected:
        for result in run_checks(estimators.get(name)):
            status = "PASS" if result.passed else "FAIL"
            print(f"{status} {name} {result.check}" + (f": {result.detail}" if result.detail else ""))
            if not result.passed:
                failed.append(f"{name} {result.check}")
    if failed:
        print(f"\n{len(failed)} check(s) failed: " + ", ".join(failed), file=sys.stderr)
        return 1
    print(f"\nall checks passed for {', '.join(selected)}")
    return 0


def parser() -> argparse.ArgumentParser:
    top = argparse.ArgumentParser(prog="rigidbench", description=__doc__)
    commands = top.add_subparsers(dest="command", required=True)
    commands.add_parser("list", help="list the registered estimators").set_defaults(run=_list)
    check = commands.add_parser("check", help="run the conformance kit on estimators (default: all)")
    check.add_argument("names", nargs="*", metavar="NAME", help="registered estimator names")
    check.set_defaults(run=_check)
    return top


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.run(args)
    except KeyError as error:  # unknown estimator: the message lists the available ones
        print(f"rigidbench: {error.args[0]}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
