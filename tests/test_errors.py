"""lfud.errors: which exceptions count as the user's, and the type check of plugin options."""

from __future__ import annotations

import pytest

from lfud.errors import ConfigError, InputError, LfudError, check_option_types, check_rules, user_error_in


class _Plugin:
    def __init__(self, rate_hz: float = 10.0, steps: int = 3, name: str = "a", flag: bool = False,
                 limit: float | None = None, untyped=1.5, anything: list | None = None):
        pass


@pytest.mark.parametrize("options", [
    {"rate_hz": 10}, {"rate_hz": 2.5}, {"steps": 4}, {"name": "b"}, {"flag": True}, {"limit": None}, {"limit": 3},
    {"untyped": 2}, {"anything": [1, "x"]},
])
def test_option_types_that_fit_pass(options):
    check_option_types(_Plugin, options, "group")


@pytest.mark.parametrize("options, message", [
    ({"rate_hz": "foo"}, "group.rate_hz must be a number, got 'foo'"),
    ({"rate_hz": True}, "group.rate_hz must be a number, got True"),
    ({"steps": 2.5}, "group.steps must be an integer, got 2.5"),
    ({"name": 3}, "group.name must be a string, got 3"),
    ({"flag": 1}, "group.flag must be true or false, got 1"),
    ({"limit": "x"}, "group.limit must be a number or null, got 'x'"),
    ({"untyped": "x"}, "group.untyped must be a number, got 'x'"),  # from the default's type
])
def test_option_types_that_do_not_fit_name_the_option(options, message):
    with pytest.raises(ConfigError) as info:
        check_option_types(_Plugin, options, "group")
    assert str(info.value) == message
    assert isinstance(info.value, ValueError)  # callers that catch ValueError keep working


def test_the_user_error_is_found_through_wrapping_exceptions():
    try:
        try:
            raise InputError("bad file")
        except InputError as err:
            raise RuntimeError("Error in call to target") from err
    except RuntimeError as outer:
        found = user_error_in(outer)
    assert isinstance(found, LfudError) and str(found) == "bad file"
    assert user_error_in(ValueError("a bug")) is None


def test_an_error_raised_from_none_while_handling_a_user_error_is_not_the_users():
    try:
        try:
            raise InputError("bad file")
        except InputError:
            raise RuntimeError("a bug in the handler") from None
    except RuntimeError as outer:
        assert user_error_in(outer) is None


def test_an_unannotated_integer_default_takes_a_number():
    class Plugin:
        def __init__(self, scale=1):
            pass

    check_option_types(Plugin, {"scale": 0.5}, "group")
    with pytest.raises(ConfigError, match="group.scale must be a number"):
        check_option_types(Plugin, {"scale": "x"}, "group")


def test_an_option_the_plugin_does_not_take_is_named_with_the_closest_one():
    with pytest.raises(ConfigError, match=r"group\.rate_hs is not an option of .*_Plugin; did you mean group\.rate_hz\?$"):
        check_option_types(_Plugin, {"rate_hs": 10.0}, "group")
    with pytest.raises(ConfigError, match=r"group\.zzz is not an option of .*_Plugin; its options: rate_hz, steps, name, flag"):
        check_option_types(_Plugin, {"zzz": 10.0}, "group")

    class TakesAnything:
        def __init__(self, **options):
            pass

    check_option_types(TakesAnything, {"whatever": 1}, "group")


def test_check_rules_names_the_first_option_that_breaks_its_rule_and_skips_those_without_one():
    """One rule checker for the segmenters' ``constraints`` and replay's ``ARGUMENT_RULES``."""
    rules = {"n": (lambda v: v >= 1, "must be >= 1"), "scale": (lambda v: 0 < v <= 1, "must be in (0, 1]")}
    check_rules(rules, n=2, scale=0.5, unruled="anything")
    with pytest.raises(ConfigError, match=r"^n must be >= 1, got 0$"):
        check_rules(rules, n=0, scale=2.0)
    with pytest.raises(ConfigError, match=r"^scale must be in \(0, 1\], got 'x'$"):  # a value the test cannot compare
        check_rules(rules, scale="x")
