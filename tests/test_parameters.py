"""The chapters' parameters cells, read and checked before any run (dkrc_lib.book.parameters)."""

import pytest

from dkrc_lib.book import parameters
from dkrc_lib.book.parameters import Parameter, check_parameters, parse_kind, read_parameters

CELL = '''\
profile = "paper"  # "quick" (CI) or "paper"
seed = 0  # training seed of the model shown in detail
n_checks: "int in [1, inf)" = 10_000  # random (state, torque) pairs
horizons: "ints in [1, inf)" = [1, 2, 5]  # prediction horizons (steps)
noise_low: "float in (0, 1]" = 0.6  # lower bound of the noise ratio
scale = 2.5
label = "x"  # a name
verbose = False
sizes = [250, 500]
weights = [0.5, 1]
'''


def test_read_parameters_kinds_defaults_and_help():
    params = read_parameters(CELL)
    assert list(params) == ["profile", "seed", "n_checks", "horizons", "noise_low", "scale", "label", "verbose",
                            "sizes", "weights"]
    assert params["n_checks"] == Parameter("n_checks", 10_000, "int in [1, inf)", "random (state, torque) pairs")
    assert params["horizons"].default == [1, 2, 5] and params["horizons"].kind == "ints in [1, inf)"
    assert params["noise_low"].kind == "float in (0, 1]"
    assert params["profile"].help == '"quick" (CI) or "paper"'
    assert params["scale"].help == ""
    # kinds inferred from the defaults; a seed is always a non-negative integer
    inferred = {name: params[name].kind for name in ("profile", "seed", "scale", "label", "verbose", "sizes", "weights")}
    assert inferred == {"profile": "str", "seed": "int in [0, 4294967295]", "scale": "float", "label": "str",
                        "verbose": "bool", "sizes": "ints", "weights": "floats"}


@pytest.mark.parametrize("source, match", [
    ("x = 1 +", "the parameters cell does not parse"),
    ("print(1)", "line 1 of the parameters cell is not 'name = value'"),
    ("a = b = 1", "line 1 of the parameters cell is not 'name = value'"),
    ("n = len([1])", "parameter n: its default is not a literal"),
    ("n: int = 3", 'parameter n: its kind must be a string such as "int in \\[1, inf\\)"'),
    ('n: "integer" = 3', "unknown parameter kind 'integer'"),
    ('n: "int in [1, inf)" = 0', r"parameter n must be an integer in \[1, inf\), got 0"),
    ("n = None", "parameter n: give it a kind, its default None has none"),
    ("n = []", "parameter n: give it a kind, its default \\[\\] has none"),
])
def test_read_parameters_refuses_bad_cells(source, match):
    with pytest.raises(ValueError, match=match):
        read_parameters(source)


def test_parse_kind():
    assert parse_kind("int") == ("int", None, True, None, True)
    assert parse_kind("int in [1, inf)") == ("int", 1.0, True, None, False)
    assert parse_kind("float in (0, 1]") == ("float", 0.0, False, 1.0, True)
    assert parse_kind(" floats in [-inf, 2.5) ") == ("floats", None, True, 2.5, False)
    for bad in ("integer", "int in 1, 2", "int in [1, 2", "list", ""):
        with pytest.raises(ValueError, match="unknown parameter kind"):
            parse_kind(bad)
    with pytest.raises(ValueError, match="a str parameter takes no interval"):
        parse_kind("str in [1, 2]")
    with pytest.raises(ValueError, match="a bool parameter takes no interval"):
        parse_kind("bool in [0, 1]")


DECLARED = read_parameters(CELL)


def test_check_parameters_converts_and_accepts_ints_for_floats():
    out = check_parameters("ch", DECLARED, {"noise_low": 1, "scale": 3, "n_checks": 5, "horizons": (2, 3),
                                            "weights": [1, 2], "profile": "quick", "seed": 4, "verbose": True})
    assert out == {"noise_low": 1.0, "scale": 3.0, "n_checks": 5, "horizons": [2, 3], "weights": [1.0, 2.0],
                   "profile": "quick", "seed": 4, "verbose": True}
    assert type(out["noise_low"]) is float and type(out["scale"]) is float
    assert check_parameters("ch", DECLARED, {}) == {}


def test_check_parameters_refuses_unknown_names_listing_the_known_ones():
    with pytest.raises(ValueError, match="chapter ch has no parameter 'bogus'; its parameters are profile, seed, "
                                         "n_checks, horizons, noise_low, scale, label, verbose, sizes, weights"):
        check_parameters("ch", DECLARED, {"seed": 1, "bogus": 1})


@pytest.mark.parametrize("name, value, match", [
    ("n_checks", "abc", r"parameter n_checks must be an integer in \[1, inf\), got 'abc'"),
    ("n_checks", 2.0, r"parameter n_checks must be an integer in \[1, inf\), got 2.0"),
    ("n_checks", True, "parameter n_checks must be an integer"),
    ("n_checks", 0, r"parameter n_checks must be an integer in \[1, inf\), got 0"),
    ("noise_low", 0.0, r"parameter noise_low must be a number in \(0, 1\], got 0.0"),
    ("noise_low", 1.5, r"parameter noise_low must be a number in \(0, 1\], got 1.5"),
    ("noise_low", float("nan"), "parameter noise_low must be a number"),
    ("noise_low", "0.6", "parameter noise_low must be a number"),
    ("horizons", [], r"parameter horizons must be a non-empty list \(ints in \[1, inf\)\), got \[\]"),
    ("horizons", 5, "parameter horizons must be a non-empty list"),
    ("horizons", [1, 0], r"parameter horizons must be a list of integers in \[1, inf\), got \[1, 0\]"),
    ("horizons", [1, 2.5], "parameter horizons must be a list of integers"),
    ("label", 3, "parameter label must be a string, got 3"),
    ("verbose", 1, "parameter verbose must be True or False, got 1"),
    ("seed", -1, r"parameter seed must be an integer in \[0, 4294967295\], got -1"),
    ("seed", 2**32, r"parameter seed must be an integer in \[0, 4294967295\], got 4294967296"),
    ("seed", "0", "parameter seed must be an integer"),
    ("profile", "fast", "unknown profile 'fast'; choose one of quick, paper"),
])
def test_check_parameters_refuses_wrong_values(name, value, match):
    with pytest.raises(ValueError, match=match):
        check_parameters("ch", DECLARED, {name: value})


def test_interval_bounds_are_open_or_closed_as_written():
    p = Parameter("x", 0.5, "float in (0, 1]")
    assert p.check(1) == 1.0 and p.check(1e-9) == 1e-9
    with pytest.raises(ValueError, match=r"parameter x must be a number in \(0, 1\], got 0"):
        p.check(0)
    q = Parameter("k", 1, "int in [1, 3)")
    assert q.check(1) == 1 and q.check(2) == 2
    with pytest.raises(ValueError, match=r"parameter k must be an integer in \[1, 3\), got 3"):
        q.check(3)


def test_module_documents_every_kind():
    for kind in ("int", "float", "ints", "floats", "str", "bool"):
        assert f"``{kind}``" in parameters.__doc__
        parse_kind(kind)
