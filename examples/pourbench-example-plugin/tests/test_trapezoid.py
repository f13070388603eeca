"""The plugin's own conformance tests: one pytest test per pourbench check."""

from pourbench_example import TrapezoidGenerator

from pourbench.testing import parametrize_with_checks


@parametrize_with_checks([TrapezoidGenerator(), TrapezoidGenerator(alpha=10.0)])
def test_conformance(generator, check):
    check(generator)
