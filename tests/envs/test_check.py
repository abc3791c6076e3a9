"""`envs check` rows: an OK says what was checked, and no more."""

from motif_rl.envs.check import OK_MEANS, PairCheck, check_pair, format_row


def test_ok_row_says_what_was_checked():
    row = format_row(PairCheck("panda", "PushCube", True, 8, ("proprio",), 100.0))
    assert " OK " in row and "spec loads, env builds/resets/steps" in row


def test_ok_means_points_to_the_deep_check_and_a_three_demo_run():
    assert "does not mean experts can use the robot" in OK_MEANS
    assert "envs check --deep" in OK_MEANS and "demos generate --robots NAME --num 3" in OK_MEANS


def test_a_broken_env_spec_is_named_before_any_env_is_built(monkeypatch):
    import motif_rl.envs as envs

    def no_build(*a, **kw):
        raise AssertionError("the env was built although its spec does not load")

    monkeypatch.setattr(envs, "make_env", no_build)
    row = check_pair("panda", "FlyCube")
    assert not row.ok and row.error.startswith("env spec: KeyError") and "FlyCube" in row.error
    assert "FAIL" in format_row(row)
