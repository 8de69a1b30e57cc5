"""Parameter conversion of the types no scene uses yet (bool and int)."""

from dataclasses import dataclass

import pytest

from comparisons.params import InputError, param, resolve


@dataclass(frozen=True)
class Toy:
    flag: bool = param(False, doc="a switch")
    count: int = param(3, doc="a count", positive=True)

    def validate(self, method: str) -> None:
        pass


@pytest.mark.parametrize("raw, value", [("true", True), ("No", False), ("1", True), (False, False)])
def test_booleans_accept_the_usual_spellings(raw, value):
    assert resolve(Toy, "any", {"flag": raw}).flag is value


@pytest.mark.parametrize("raw", ["maybe", 2.0])
def test_other_values_for_a_boolean_are_refused(raw):
    with pytest.raises(InputError, match="parameter 'flag' expects true or false"):
        resolve(Toy, "any", {"flag": raw})


@pytest.mark.parametrize("raw, value", [("4", 4), ("1e1", 10), (7, 7)])
def test_integers_accept_integral_numbers(raw, value):
    assert resolve(Toy, "any", {"count": raw}).count == value


@pytest.mark.parametrize("raw", ["2.5", True, "many"])
def test_non_integral_values_for_an_integer_are_refused(raw):
    with pytest.raises(InputError, match="parameter 'count' expects an integer"):
        resolve(Toy, "any", {"count": raw})
