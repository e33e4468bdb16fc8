"""Finding, repairing and validating PDDL in free LLM text (Blocks and Table Clean partial domains)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from unipred_pddl.errors import InputError
from unipred_pddl.learning.effects import EffectKind
from unipred_pddl.learning.proposers.llm import prompt_domain_of_partial
from unipred_pddl.learning.proposers.pddl_extract import (
    ExtractError,
    completed_domain_pddl,
    find_blocks,
    parse_completion,
    parse_patterns,
    render_pattern,
)
from unipred_pddl.llm.prompts import Demo, completion_messages
from unipred_pddl.pddl_io import parse_domain, read_domain

ROOT = Path(__file__).resolve().parents[2]
BLOCKS = read_domain(ROOT / "domains_pddl" / "blocks" / "partial.pddl")
TABLE = read_domain(ROOT / "domains_pddl" / "table_clean" / "partial.pddl")

GOOD_BLOCKS = """(define (domain blocks)
  (:requirements :strips :typing)
  (:types robot block - object)
  (:predicates (on ?a - block ?b - block) (holding ?r - robot ?b - block) (hand-empty ?r - robot)
               (ontable ?b - block))
  (:action pick-from-table :parameters (?r - robot ?b - block)
    :precondition (and (hand-empty ?r) (ontable ?b))
    :effect (and (holding ?r ?b) (not (hand-empty ?r)) (not (ontable ?b))))
  (:action unstack :parameters (?r - robot ?b - block ?c - block)
    :precondition (and (hand-empty ?r) (on ?b ?c))
    :effect (and (holding ?r ?b) (not (hand-empty ?r)) (not (on ?b ?c))))
  (:action stack :parameters (?r - robot ?b - block ?c - block)
    :precondition (holding ?r ?b)
    :effect (and (on ?b ?c) (hand-empty ?r) (not (holding ?r ?b))))
  (:action put-on-table :parameters (?r - robot ?b - block)
    :precondition (holding ?r ?b)
    :effect (and (ontable ?b) (hand-empty ?r) (not (holding ?r ?b)))))"""


def effects_of(res, name):
    [h] = [n.hypothesis for n in res.hypotheses if n.name == name]
    return {(e.controller, int(e.kind), e.arg_map) for e in h.effects}


def test_good_completion_gives_effect_hypotheses_with_argument_maps() -> None:
    dom = prompt_domain_of_partial(BLOCKS)
    res = parse_completion(GOOD_BLOCKS, dom)
    assert res.ok and not res.problems and not res.repairs
    assert sorted(n.name for n in res.hypotheses) == ["hand-empty", "holding", "ontable"]
    assert effects_of(res, "holding") == {("pick-from-table", 1, (0, 1)), ("unstack", 1, (0, 1)),
                                          ("stack", -1, (0, 1)), ("put-on-table", -1, (0, 1))}
    assert effects_of(res, "ontable") == {("pick-from-table", -1, (1,)), ("put-on-table", 1, (1,))}
    # the given goal predicate's effects are not hypotheses; the salvaged domain reads back
    assert res.pddl is not None and parse_domain(res.pddl).has_predicate("holding")


def test_prose_wrapped_upper_case_and_renamed_parameters() -> None:
    dom = prompt_domain_of_partial(BLOCKS)
    text = GOOD_BLOCKS.replace("?r - robot ?b - block ?c - block)", "?x - robot ?y - block ?z - block)", 1)
    text = text.replace("(holding ?r ?b) (not (hand-empty ?r)) (not (on ?b ?c))",
                        "(holding ?x ?y) (not (hand-empty ?x)) (not (on ?y ?z))")
    answer = ("Let me think about the robot (it has a gripper).\n\nHere it is:\n```lisp\n" + text.upper() +
              "\n```\nThe (holding) predicate tracks the grasp.")
    res = parse_completion(answer, dom)
    assert res.ok and "read in lower case" in res.repairs
    assert ("unstack", 1, (0, 1)) in effects_of(res, "holding")


def test_truncated_completion_is_closed_and_salvaged() -> None:
    dom = prompt_domain_of_partial(BLOCKS)
    cut = GOOD_BLOCKS[: GOOD_BLOCKS.index("(:action put-on-table")] + "(:action put-on-table :parameters (?r - robot"
    res = parse_completion("```pddl\n" + cut, dom)
    assert any("closing parenthes" in r for r in res.repairs) and any("cut-off tail" in r for r in res.repairs)
    # the cut-off action is dropped (noted), the rest is kept
    assert res.ok and any("put-on-table missing" in n for n in res.notes)
    assert ("unstack", 1, (0, 1)) in effects_of(res, "holding")
    mid_atom = GOOD_BLOCKS[: GOOD_BLOCKS.index("(ontable ?b) (hand-empty ?r)") + len("(ontable ?b) (hand-em")]
    res3 = parse_completion(mid_atom, dom)
    assert res3.ok and not res3.problems  # the half atom "(hand-em" is dropped, not read as a predicate
    assert ("put-on-table", 1, (1,)) in effects_of(res3, "ontable")
    res2 = parse_completion("```pddl\n" + GOOD_BLOCKS[:-3], dom)  # only the last parentheses missing
    assert res2.ok and res2.repairs and effects_of(res2, "ontable") == {("pick-from-table", -1, (1,)),
                                                                        ("put-on-table", 1, (1,))}


def test_wrong_arity_and_unknown_type_drop_only_that_predicate() -> None:
    dom = prompt_domain_of_partial(BLOCKS)
    bad = GOOD_BLOCKS.replace("(not (ontable ?b))))", "(not (ontable ?b ?r))))", 1)
    bad = bad.replace("(hand-empty ?r - robot)", "(hand-empty ?r - gripper)")
    res = parse_completion(bad, dom)
    assert [n.name for n in res.hypotheses] == ["holding"]
    text = " | ".join(res.problems)
    assert "ontable: wrong arity in pick-from-table" in text and "unknown type gripper" in text


def test_changed_actions_or_types_reject_the_answer() -> None:
    dom = prompt_domain_of_partial(BLOCKS)
    r1 = parse_completion(GOOD_BLOCKS.replace("put-on-table", "put-down"), dom)
    assert not r1.ok and "unknown action(s) put-down" in (r1.rejected or "")
    r2 = parse_completion(GOOD_BLOCKS.replace("(:types robot block - object)", "(:types robot block table)"), dom)
    assert not r2.ok and "types were changed" in (r2.rejected or "")
    r3 = parse_completion(GOOD_BLOCKS.replace("(:action stack :parameters (?r - robot ?b - block ?c - block)",
                                              "(:action stack :parameters (?r - robot ?b - block)"), dom)
    assert not r3.ok and "parameters of action stack were changed" in (r3.rejected or "")


@pytest.mark.parametrize("garbage", ["", "I cannot help with that.", "(((((", "(define (domain",
                                     "```pddl\n(define (domain x) (:predicates (p ?a - robot)) junk))))\n```"])
def test_garbage_is_rejected_with_a_reason(garbage: str) -> None:
    res = parse_completion(garbage, prompt_domain_of_partial(BLOCKS))
    assert not res.ok and res.reason()


def test_patterns_in_free_text_and_repeated_effects() -> None:
    dom = prompt_domain_of_partial(TABLE)
    answer = """Two ideas:
```pddl
(:pattern (holding ?a - robot ?b - toy)
  (pick-toy-from-table (holding ?r ?t))
  (place-toy-in-box (not (holding ?r ?t))))
(:pattern (near ?a - robot ?b - box)
  (pull-box (near ?r ?b))
  (push-box (not (near ?r ?b)) (near ?r ?b)))
(:pattern (bad ?a - robot ?b - toy) (pick-toy-from-table (bad ?r)))
```"""
    res = parse_patterns(answer, dom)
    names = [n.name for n in res.hypotheses]
    assert names.count("holding") == 1 and names.count("near") == 2 and "bad" not in names
    assert any("bad: wrong arity" in p for p in res.problems)
    h = res.hypotheses[0].hypothesis
    assert h.effect_of("pick-toy-from-table").kind is EffectKind.ADD
    again = parse_patterns(render_pattern("holding", h, dom), dom)
    assert again.hypotheses[0].hypothesis == h


def test_no_semantics_hides_names_and_maps_answers_back() -> None:
    dom = prompt_domain_of_partial(TABLE, no_semantics=True)
    prompt = completion_messages(dom, [Demo((("in-box", "toy0", "box0"),),
                                            (("pick-toy-from-table", ("robot0", "toy0", "table0")),))])[1].content
    for word in ("pick", "place", "wipe", "towel-from", "in-box", "clean", "table-clean"):
        assert word not in prompt.replace("table0", "").replace("(:types robot toy box towel table", "")
    a = dom.action_shown("place-toy-in-box")
    answer = f"(:pattern (p ?x - robot ?y - toy) ({a.name} (not (p {a.params[0]} {a.params[1]}))))"
    [nh] = parse_patterns(answer, dom).hypotheses
    assert nh.hypothesis.effects[0].controller == "place-toy-in-box"


def test_find_blocks_prefers_fenced_code_and_completed_pddl_reads_back() -> None:
    blocks = find_blocks("(define (domain a)) then ```pddl\n(define (domain b))\n```", "define")
    assert [b.text for b in blocks] == ["(define (domain b))"]
    dom = prompt_domain_of_partial(TABLE)
    res = parse_patterns("(:pattern (holding ?a - robot ?b - toy) (pick-toy-from-table (holding ?r ?t)))", dom)
    text = completed_domain_pddl(dom, [(n.name, n.hypothesis) for n in res.hypotheses])
    assert parse_domain(text).operator("pick-toy-from-table").add_atoms


SATELLITES = read_domain(ROOT / "domains_pddl" / "satellites" / "partial.pddl")


def line_col(text: str, needle: str) -> tuple[int, int]:
    at = text.index(needle)
    return text.count("\n", 0, at) + 1, at - (text.rfind("\n", 0, at) + 1) + 1


def test_prose_fences_and_two_domains_the_last_one_counts() -> None:
    dom = prompt_domain_of_partial(BLOCKS)
    draft = GOOD_BLOCKS.replace("ontable", "on-table")
    answer = ("First a draft (it may be wrong:\n```pddl\n" + draft + "\n```\n"
              "Hmm :-) the name is off. Final answer; the (:action forms) are unchanged:\n\n```lisp\n"
              + GOOD_BLOCKS + "\n```\nDone)")
    assert [b.text for b in find_blocks(answer, "define")] == [draft.lower(), GOOD_BLOCKS.lower()]
    res = parse_completion(answer, dom)
    assert res.ok and not res.problems and not res.repairs
    assert sorted(n.name for n in res.hypotheses) == ["hand-empty", "holding", "ontable"]
    # a final block that cannot be read at all leaves the model's previous block
    deep = "(define (domain blocks) (:action stack :effect " + "(and " * 300 + ")" * 300 + "))"
    res2 = parse_completion(f"```pddl\n{draft}\n```\nor rather\n```pddl\n{deep}\n```", dom)
    assert res2.ok and "on-table" in [n.name for n in res2.hypotheses]


def test_forall_delete_next_to_its_add_is_written_as_an_exclusive_add() -> None:
    dom = prompt_domain_of_partial(SATELLITES)
    answer = """```pddl
(define (domain satellites) (:requirements :strips :typing :conditional-effects)
  (:types satellite target - object)
  (:predicates (sees ?s - satellite ?t - target) (calibrated ?s - satellite))
  (:action move-to :parameters (?sat - satellite ?to - target)
    :effect (and (forall (?other - target) (not (sees ?sat ?other))) (sees ?sat ?to) (not (calibrated ?sat))))
  (:action calibrate :parameters (?s - satellite ?t - target) :effect (calibrated ?s)))
```"""
    res = parse_completion(answer, dom)
    assert res.ok, res.reason()
    [sees] = [n.hypothesis for n in res.hypotheses if n.name == "sees"]
    assert [(e.controller, int(e.kind), e.arg_map, e.exclusive) for e in sees.effects] == [("move-to", 1, (0, 1), 1)]
    assert res.pddl is not None and "(forall (?o - target) (not (sees ?s ?o)))" in res.pddl
    move = parse_domain(res.pddl).operator("move-to")
    quantified = [c for c in move.effects if c.variables]
    assert [(str(c.delete[0].predicate), [t.name for t in c.delete[0].terms]) for c in quantified] == \
        [("sees", ["?s", "?o"])]
    assert {str(a.predicate) for c in move.effects if not c.variables for a in c.add} == {"sees"}


def test_deep_nesting_is_a_clear_extract_error_not_a_recursion_error() -> None:
    dom = prompt_domain_of_partial(BLOCKS)
    deep = "```pddl\n(define (domain blocks)\n (:action stack :effect " + "(and " * 100_000 + ")" * 100_000 + "))\n```"
    [block] = find_blocks(deep, "define")
    assert repr(block).startswith("Block(text='(define (domain blocks)")  # shown without walking the form
    with pytest.raises(ExtractError, match="nests deeper than 200 levels") as err:
        block.checked_form()
    assert isinstance(err.value, InputError) and isinstance(err.value, ValueError)
    assert "line 2, column 1" in str(err.value)  # where the form starts in the answer
    res = parse_completion(deep, dom)
    assert not res.ok and "nests deeper" in res.reason()
    # prose nested and left open around a good domain does not matter; nor does an unbalanced answer
    res2 = parse_completion("(" * 100_000 + GOOD_BLOCKS, dom)
    assert res2.ok and not res2.repairs  # the prose lists were closed, not the domain
    assert not parse_completion("(" * 100_000 + ")" * 50_000, dom).ok
    bad = parse_patterns("(:pattern (p ?a - robot) " + "(" * 100_000 + ")" * 100_001, prompt_domain_of_partial(TABLE))
    assert not bad.ok and "nests deeper" in bad.reason()


def test_problems_say_where_in_the_answer() -> None:
    dom = prompt_domain_of_partial(BLOCKS)
    text = GOOD_BLOCKS.replace("(holding ?r ?b) (not (hand-empty ?r)) (not (on ?b ?c))",
                               "(holding ?r ?b) (gripping ?r ?b) (not (hand-empty ?z))")
    answer = "Here you are.\n```pddl\n" + text + "\n```"
    res = parse_completion(answer, dom)
    line, col = line_col(answer, "(gripping")
    problems = " | ".join(res.problems)
    assert f"predicate gripping (used in unstack, line {line}, column {col}) is not declared" in problems
    line, col = line_col(answer, "?z")
    [var] = [p for p in res.problems if "?z" in p]
    assert var.startswith("predicate hand-empty:") and f"line {line}, column {col}" in var
    assert sorted(n.name for n in res.hypotheses) == ["holding", "ontable"]


def test_the_prompt_text_and_the_completed_domain_describe_the_same_partial_domain() -> None:
    for partial in (BLOCKS, TABLE, SATELLITES):
        for hidden in (False, True):
            dom = prompt_domain_of_partial(partial, no_semantics=hidden)
            shown = parse_domain(dom.to_pddl())
            written = parse_domain(completed_domain_pddl(dom, []))
            assert (shown.name, shown.types, shown.predicates) == (written.name, written.types, written.predicates)
            assert [(o.name, o.parameters, o.effects) for o in shown.operators] == \
                [(o.name, o.parameters, o.effects) for o in written.operators]


def test_reading_an_answer_does_not_import_lark() -> None:
    code = ("import sys\nfrom pathlib import Path\n"
            "from unipred_pddl.learning.proposers.llm import prompt_domain_of_partial\n"
            "from unipred_pddl.learning.proposers.pddl_extract import parse_completion\n"
            "from unipred_pddl.pddl_io import read_domain\n"
            f"dom = prompt_domain_of_partial(read_domain({str(ROOT / 'domains_pddl' / 'blocks' / 'partial.pddl')!r}))\n"
            f"assert parse_completion({GOOD_BLOCKS!r}, dom).ok\n"
            "print('LARK', 'lark' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "LARK False" in out
