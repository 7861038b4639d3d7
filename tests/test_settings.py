"""The settings object: defaults, presets, overrides, TOML round trip, clear errors."""

import math

import pytest

from chair_imagination.settings import Settings, SettingsError


def test_defaults_are_the_papers():
    s = Settings()
    assert s.stability.grid_step_rad == pytest.approx(math.pi / 10)
    assert s.stability.max_steps == 1000 and s.stability.window_steps == 50
    assert s.stability.drop_clearance_m == pytest.approx(0.05)
    assert s.stability.restitution == pytest.approx(0.1)
    assert s.sitting.yaw_count * s.sitting.position_count == 54
    assert s.sitting.drop_height_m == pytest.approx(0.15)
    assert (s.decision.S_thr, s.decision.N_thr, s.decision.s_thr) == (5.0, 4, 0.1)
    assert s.decision.rule == "paper" and s.decision.quality == "paper"
    assert s.affordance.contact_rule == "paper"
    assert s.preprocess.density_kg_m3 == 600.0
    assert not s.sitting.early_stop and not s.stability.early_stop


def test_reference_preset_reproduces_the_code():
    s = Settings.preset("reference")
    assert s.stability.grid_step_rad == pytest.approx(2 * math.pi / 15)
    assert s.stability.max_steps == 1200 and s.stability.restitution == 0.0
    assert s.decision.rule == "reference" and s.affordance.contact_rule == "reference"


def test_toml_round_trip_and_partial_files(tmp_path):
    for name in ("paper", "reference", "fast", "ci"):
        s = Settings.preset(name)
        path = tmp_path / f"{name}.toml"
        s.to_toml(path)
        assert Settings.from_toml(path) == s
    partial = tmp_path / "partial.toml"
    partial.write_text('preset = "fast"\n[decision]\nS_thr = 3.5\n')
    s = Settings.from_toml(partial)
    assert s.decision.S_thr == 3.5 and s.sitting.early_stop and s.preset_name == "fast"
    # the file overrides a base preset given by the caller
    partial.write_text('[decision]\nN_thr = 6\n')
    s = Settings.from_toml(partial, base="reference")
    assert s.decision.N_thr == 6 and s.decision.rule == "reference"


@pytest.mark.parametrize("text, words", [
    ("[decision]\nS_thr = 'high'\n", "decision.S_thr must be a number"),
    ("[decision]\nrule = 'vote'\n", "decision.rule must be one of"),
    ("[nonsense]\nx = 1\n", "unknown setting 'nonsense'"),
    ("[sitting]\nyaw_count = 2.5\n", "sitting.yaw_count must be an integer"),
    ("preset = 'turbo'\n", "unknown preset"),
    ("this is not toml", "not a valid TOML file"),
])
def test_bad_settings_files_name_the_file_and_the_problem(tmp_path, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SettingsError) as err:
        Settings.from_toml(path)
    assert str(path) in str(err.value) and words in str(err.value)


def test_replace_with_partial_sections():
    s = Settings().replace(decision={"S_thr": 4.0}, workers=2)
    assert s.decision.S_thr == 4.0 and s.decision.N_thr == 4 and s.workers == 2
    with pytest.raises(SettingsError):
        Settings().replace(decision={"bogus": 1})


def test_a_replaced_setting_names_its_successor():
    import pytest

    from chair_imagination.settings import Settings, SettingsError

    with pytest.raises(SettingsError, match="fallen_pelvis_margin_m"):
        Settings.from_dict({"sitting": {"fallen_pelvis_height_m": 0.1}})
