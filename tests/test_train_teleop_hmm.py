"""Tests of ``intentsim train teleop-hmm``."""

from intentsim.diagrams.commands.cli import main
from intentsim.systems.teleop.phase_hmm_bank import load_phase_bank


def test_train_command(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("duration: 20.0\n")
    out = tmp_path / "new" / "m.npz"  # a folder that does not exist yet is made
    assert main(["train", "teleop-hmm", "--out", str(out), "--scenario", str(scenario),
                 "--sequences", "3"]) == 0
    bank = load_phase_bank(out)
    assert bank.classes == ("transport", "positioning") and bank.n_features == 256
    report = (tmp_path / "new" / "m.json").read_text()
    assert '"selected_states"' in report
    printed = capsys.readouterr().out
    assert "{" not in printed  # a table, not Python dicts
    assert "states CV accuracy full rank" in " ".join(printed.split())
    # a file where the folder should be: refused before any training
    assert main(["train", "teleop-hmm", "--out", str(out / "m.npz")]) == 2
