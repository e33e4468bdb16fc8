"""Check PDDL files: ``python -m unipred_pddl.pddl_io DOMAIN [PROBLEM ...] [--write]``.

Reads the domain and each problem, prints warnings and the first error as
``file:line:col: error: ...`` (no traceback) and exits 0 when everything reads, 2 otherwise.
``--write`` prints what the writer makes of the files (normalised PDDL).
"""

from __future__ import annotations

import argparse
import sys
import warnings

from . import PDDLError, PDDLWarning, read_domain, read_problem, write_domain, write_problem


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m unipred_pddl.pddl_io", description=__doc__.splitlines()[0])
    ap.add_argument("domain")
    ap.add_argument("problems", nargs="*")
    ap.add_argument("--write", action="store_true", help="print the files as the writer writes them")
    args = ap.parse_args(argv)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PDDLWarning)
        try:
            domain = read_domain(args.domain)
            if args.write:
                sys.stdout.write(write_domain(domain))
            for path in args.problems:
                problem = read_problem(path, domain)
                if args.write:
                    sys.stdout.write(write_problem(problem, domain))
        except PDDLError as e:
            _show(caught)
            print(e, file=sys.stderr)
            return 2
    _show(caught)
    return 0


def _show(caught: list[warnings.WarningMessage]) -> None:
    for w in caught:
        print(w.message, file=sys.stderr)


if __name__ == "__main__":
    try:
        raise SystemExit(main())
    except BrokenPipeError:  # e.g. piped into `head`
        sys.stderr.close()
        raise SystemExit(0) from None
