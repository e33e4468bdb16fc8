"""Plan an exported learned domain with Fast Downward, the built-in planner and unified-planning.

    python examples/plan_learned_domain_with_fd.py runs/table_clean/pddl

Expects ``domain.pddl`` and ``problems/*.pddl`` as written by ``unipred export`` or
``LearnedModel.export_pddl`` (learn_table_clean.py writes them). Fast Downward reads the
``:derived`` axioms directly; unified-planning 1.3.0 has no derived predicates, so the bridge
inlines them (non-recursive axioms only). Every plan is checked by our validator and by VAL.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

from unipred_pddl.pddl_io import read_task
from unipred_pddl.planning import plan, run_val, validate_plan
from unipred_pddl.planning.fd import solve_files
from unipred_pddl.planning.up_bridge import solve_with_up
from unipred_pddl.planning.validate import ValNotInstalledError


def main(folder: Path) -> int:
    console = Console()
    domain = folder / "domain.pddl"
    problems = sorted((folder / "problems").glob("*.pddl"))
    if not domain.is_file() or not problems:
        console.print(f"[red]expected {domain} and {folder / 'problems'}/*.pddl (run learn_table_clean.py)")
        return 2
    table = Table("problem", "planner", "status", "length", "seconds", "ours", "VAL")
    ok = True
    for prob in problems:
        task = read_task(domain, prob)
        built = plan(task, search="gbfs", heuristic="hff", time_limit=30)
        fd = solve_files(domain, prob, timeout=30)
        up = solve_with_up(task, "fast-downward", timeout=30)
        for name, solved, steps, secs in (
            ("built-in gbfs/hff", built.solved, [(s.operator, s.objects) for s in (built.plan or ())],
             built.stats.total_seconds),
            ("fast downward", fd.status == "solved", list(fd.plan), fd.seconds),
            ("unified-planning", up.status == "solved", list(up.plan), up.seconds),
        ):
            ours = validate_plan(task, steps).valid if solved else False
            try:
                pf = folder / f"{prob.stem}.{name.split()[0]}.plan"
                pf.write_text("".join("(" + " ".join((n, *o)) + ")\n" for n, o in steps))
                val = run_val(domain, prob, pf).valid if solved else None
            except ValNotInstalledError:
                val = None
            ok &= bool(solved and ours and val is not False)
            table.add_row(prob.stem, name, "solved" if solved else "not solved", str(len(steps)),
                          f"{secs:.2f}", str(ours), str(val))
    console.print(table)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/table_clean/pddl")))
