"""The exception tree: every error raised on purpose is a ``UnipredError``; bad input is an
``InputError`` (exit 2 on the command line) and keeps its standard-library base."""

from __future__ import annotations

import pytest

from unipred_pddl.data import DatasetFormatError
from unipred_pddl.errors import InputError, ToolMissingError, UnipredError
from unipred_pddl.llm.client import BudgetExhausted, LLMError, ReplayMiss
from unipred_pddl.logic import UnstratifiableAxiomsError
from unipred_pddl.logic.inline import RecursiveAxiomsError
from unipred_pddl.pddl_io import PDDLError
from unipred_pddl.planning.fd import FastDownwardNotFound
from unipred_pddl.planning.grounding import GroundingError
from unipred_pddl.planning.up_bridge import UnsupportedForUP
from unipred_pddl.planning.validate import ValNotInstalledError


@pytest.mark.parametrize(("error", "std_base"), [
    (PDDLError("bad", "d.pddl", 3, 4), ValueError),
    (GroundingError("no cost"), ValueError),
    (UnsupportedForUP("either"), ValueError),
    (RecursiveAxiomsError(["p", "p"]), ValueError),
    (UnstratifiableAxiomsError(["p", "p"]), ValueError),
    (DatasetFormatError("m.json", "format", "missing"), ValueError),
    (ReplayMiss("no recorded answer"), RuntimeError),
])
def test_input_errors_keep_their_standard_base(error: Exception, std_base: type[Exception]) -> None:
    assert isinstance(error, InputError) and isinstance(error, UnipredError)
    assert isinstance(error, std_base)


@pytest.mark.parametrize(("error", "std_base"), [
    (FastDownwardNotFound("no FD"), RuntimeError),
    (ValNotInstalledError("no VAL"), RuntimeError),
    (LLMError("timeout", "timeout"), RuntimeError),
    (BudgetExhausted("spent"), RuntimeError),
])
def test_environment_errors_are_not_input_errors(error: Exception, std_base: type[Exception]) -> None:
    assert isinstance(error, UnipredError) and not isinstance(error, InputError)
    assert isinstance(error, std_base)
    assert isinstance(error, ToolMissingError) == isinstance(error, (FastDownwardNotFound, ValNotInstalledError))


def test_a_replay_miss_is_still_caught_as_an_llm_error() -> None:
    with pytest.raises(LLMError) as err:
        raise ReplayMiss("no recorded answer")
    assert err.value.kind == "replay_miss"
