"""The embedded default demo: Table Clean, planned with the built-in planner and Fast Downward.

Reads the Table Clean oracle domain (derived predicates: the table is clear when no toy is on it,
and wiping needs that), plans every bundled problem with the built-in GBFS (derived closure in
every state) and with Fast Downward, validates each plan with our validator and with VAL, and
prints the plans and a summary table. No network, key or GPU.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from rich.console import Console
from rich.table import Table

from unipred_pddl.pddl_io import read_task
from unipred_pddl.planning import plan, run_val, validate_plan
from unipred_pddl.planning.fd import solve_files
from unipred_pddl.planning.validate import ValNotInstalledError

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = ROOT / "domains_pddl" / "table_clean" / "oracle.pddl"


def main() -> int:
    console = Console()
    console.rule("[bold]unipred-pddl demo: Table Clean (oracle PDDL with :derived)")
    table = Table("problem", "planner", "status", "length", "seconds", "ours", "VAL")
    ok = True
    for problem in sorted((DOMAIN.parent / "problems").glob("*.pddl")):
        task = read_task(DOMAIN, problem)
        built = plan(task, search="gbfs", heuristic="hff", time_limit=30)
        fd = solve_files(DOMAIN, problem, timeout=30)
        results = [
            ("built-in gbfs/hff", built.solved,
             [(s.operator, s.objects) for s in (built.plan or ())], built.stats.total_seconds),
            ("fast downward", fd.solved, list(fd.plan), fd.seconds),
        ]
        for name, solved, steps, seconds in results:
            ours = validate_plan(task, steps) if solved else None
            val = _val(problem, steps) if solved else "-"
            good = bool(solved and ours and ours.valid and val == "valid")
            ok &= good
            table.add_row(problem.stem, name, "solved" if solved else "NOT solved", str(len(steps)),
                          f"{seconds:.3f}", "valid" if ours and ours.valid else "INVALID", val)
            if name.startswith("built-in"):
                console.print(f"[bold]{problem.stem}[/] (built-in): " + " ".join(
                    "(" + " ".join((op, *args)) + ")" for op, args in steps))
    console.print(table)
    console.print("[green]all plans valid[/]" if ok else "[red]some plan failed[/]")
    return 0 if ok else 1


def _val(problem: Path, steps: list[tuple[str, tuple[str, ...]]]) -> str:
    with tempfile.TemporaryDirectory() as tmp:
        plan_file = Path(tmp) / "plan.txt"
        plan_file.write_text("".join("(" + " ".join((op, *args)) + ")\n" for op, args in steps))
        try:
            return run_val(DOMAIN, problem, plan_file).verdict
        except ValNotInstalledError:
            return "n/a"


if __name__ == "__main__":
    sys.exit(main())
