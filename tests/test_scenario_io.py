import pytest

from intentsim.diagrams.prosthesis import scenario as ps
from intentsim.diagrams.shared.scenario_io import ScenarioError, dump_scenario


def test_good_file_with_tags(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("seed: 4\nsource: !ReachingHuman {intended_item: 2}\n"
                    "prefilter: !SavitzkyGolay {window: 8}\nestimator: !NoEstimator {}\n")
    scenario = ps.load_prosthesis_scenario(path)
    assert scenario.seed == 4 and scenario.source.intended_item == 2
    assert isinstance(scenario.prefilter, ps.SavitzkyGolay) and scenario.prefilter.window == 8
    assert scenario.prefilter.order == 1  # default kept


def test_misspelt_key_names_key_and_file(tmp_path):
    path = tmp_path / "typo.yaml"
    path.write_text("sed: 4\n")
    with pytest.raises(ScenarioError) as info:
        ps.load_prosthesis_scenario(path)
    assert "sed" in str(info.value) and "typo.yaml" in str(info.value)


@pytest.mark.parametrize("text, message", [
    ("seed: abc\n", "abc"),
    ("prefilter: !Median {}\n", "Median"),
    ("seed: [1\n", "malformed YAML"),
    ("tracker: {frame_rat: 3}\n", "frame_rat"),
])
def test_bad_files(text, message):
    with pytest.raises(ScenarioError, match=message):
        ps.load_prosthesis_scenario(text=text)


def test_missing_file():
    with pytest.raises(ScenarioError, match="cannot read"):
        ps.load_prosthesis_scenario("/nonexistent/scenario.yaml")


def test_dump_round_trip():
    scenario = ps.ProsthesisScenario(seed=7, prefilter=ps.NoPrefilter())
    again = ps.load_prosthesis_scenario(text=dump_scenario(scenario))
    assert again == scenario


@pytest.mark.parametrize("text, message", [
    ("tracker: 3\n", "tracker: expected a mapping"),
    ("tracker: {frame_rate: fast}\n", "tracker.frame_rate: expected a number"),
    ("estimator: !ParticleFilter {num_particles: 1.5}\n", "num_particles: expected an integer"),
    ("source: !ReachingHuman {population: {lift_mn: 3}}\n", "source.population.lift_mn"),
    ("estimator: !Foo {}\n", "unknown choice !Foo"),
    ("tracker: {noise_std: [0.1, x, 0.2]}\n", r"noise_std\[1\]"),
])
def test_errors_name_the_key(text, message):
    with pytest.raises(ScenarioError, match=message):
        ps.load_prosthesis_scenario(text=text)
