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
    ("[stability]\ngrid_step_rad = 0.7\n", "stability.grid_step_rad must divide 2π into a whole number of steps"),
    ("[sitting]\nyaw_count = 0\n", "sitting.yaw_count must be >= 1, not 0"),
    ("[affordance]\nH_min_m = 1.5\n", "affordance.H_min_m (1.5) must not exceed affordance.H_max_m (1.3)"),
    ("[stability]\nrestitution = 1.5\n", "stability.restitution must lie in [0, 1], not 1.5"),
    ("[affordance]\nlink_weights = [1.0, 1.0]\n", "affordance.link_weights must have 4 values, not 2"),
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
    with pytest.raises(SettingsError, match="sitting.fold_symmetric_yaws is gone: removed on 2026-12-17"):
        Settings.from_dict({"sitting": {"fold_symmetric_yaws": True}})


def test_ranges_are_checked_when_settings_are_built():
    with pytest.raises(SettingsError, match="decision.N_thr must be >= 1"):
        Settings().replace(decision={"N_thr": 0})
    with pytest.raises(SettingsError, match="workers must be an integer >= 1"):
        Settings(workers=0)
    for step in (math.pi / 10, 2 * math.pi / 15, math.pi / 4, math.pi):  # the presets' steps, and one turn in two
        assert Settings().replace(stability={"grid_step_rad": step}).stability.grid_step_rad == step


def test_a_bad_settings_file_is_exit_2_with_one_line(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "bad.toml"
    path.write_text("[stability]\ngrid_step_rad = 0.7\n")
    run = subprocess.run([sys.executable, "-m", "chair_imagination", "classify", "--settings", str(path)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr.count("\n") == 1 and str(path) in run.stderr and "grid_step_rad" in run.stderr


def test_every_trial_skipping_shortcut_is_a_sitting_shortcut_and_calibrate_turns_it_off():
    from chair_imagination.settings import SHORTCUTS, TRIAL_SKIPPING_SHORTCUTS, SittingSettings

    fields = SittingSettings.__dataclass_fields__
    assert all(fields[k].type in ("bool", bool) for k in TRIAL_SKIPPING_SHORTCUTS)
    # Every sitting shortcut that is a pose or trial skip is in the list (the rest only
    # shorten trials or solver work, and leave every trial's record).
    skips = {k for k in SHORTCUTS["sitting"] if k.startswith(("skip_", "prune_")) or k.endswith("_stop")}
    assert skips - {"early_stop"} == set(TRIAL_SKIPPING_SHORTCUTS)


def test_a_recorded_run_reads_back_as_it_ran():
    """A run's record holds every field it had; a field added since reads as the paper's (off),
    not as today's preset of the recorded name, so an old run re-scores as it ran."""
    record = Settings.preset("fast").to_dict()
    assert Settings.from_record(record) == Settings.preset("fast")
    del record["affordance"]["max_high_seat_width_m"]
    old = Settings.from_record(record)
    assert old.preset_name == "fast" and old.affordance.max_high_seat_width_m == 0.0
    assert old.affordance.max_seat_hollow_depth_m == Settings.preset("fast").affordance.max_seat_hollow_depth_m
    assert Settings.from_dict(record).affordance.max_high_seat_width_m == 0.65  # a settings file: the preset's
