"""unipred-pddl: learn symbolic world models (predicates, operators, samplers) from demonstrations."""

__version__ = "0.1.0"
