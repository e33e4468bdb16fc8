"""Symbolic core: types, objects, predicates, atoms, formulas, operators, axioms, tasks."""

from .axioms import Axiom, UnstratifiableAxiomsError, derived_closure, stratify
from .domain import Domain, Problem, Task
from .formulas import (
    FALSE,
    TRUE,
    And,
    Equals,
    Exists,
    Forall,
    Formula,
    Imply,
    IsOfType,
    Not,
    Or,
    Universe,
    atoms_with_polarity,
    conjunction,
    evaluate,
    free_variables,
    predicates_in,
    substitute,
    to_nnf,
)
from .operators import Cost, EffectClause, Function, FunctionTerm, Operator
from .predicates import Atom, GroundAtom, Predicate, PredicateKind, sort_atoms
from .terms import OBJECT_TYPE, ROOT_TYPE, Object, Term, Type, TypeHierarchy, Variable

__all__ = [
    "FALSE", "OBJECT_TYPE", "ROOT_TYPE", "TRUE", "And", "Atom", "Axiom", "Cost", "Domain",
    "EffectClause", "Equals", "Exists", "Forall", "Formula", "Function", "FunctionTerm",
    "GroundAtom", "Imply", "IsOfType", "Not", "Object", "Operator", "Or", "Predicate",
    "PredicateKind", "Problem", "Task", "Term", "Type", "TypeHierarchy", "Universe",
    "UnstratifiableAxiomsError", "Variable", "atoms_with_polarity", "conjunction",
    "derived_closure", "evaluate", "free_variables", "predicates_in", "sort_atoms", "stratify",
    "substitute", "to_nnf",
]
