"""Policy specs on the command line: a learned policy that cannot fly the env is refused before any
episode or output, `pretrained` never shadows (or is shadowed by) a folder, and a bare path is read
as whatever policy it holds (MADAC, MAIGDT, ...)."""
from __future__ import annotations

import shutil

import pytest

from fisher.cli import main
from fisher.learn.pretrained import pretrained_path
from fisher.learn.policy import policy_algorithm
from fisher.policies import make_policy


def test_a_policy_that_does_not_fit_the_env_is_refused_before_any_output(tmp_path, capsys):
    n2 = str(pretrained_path("madac", "1", 2))
    cases = [
        (["compare", "--controllers", f"pursuit,madac:{n2}", "--agents", "3", "--episodes", "1",
          "--out", str(tmp_path / "c")], "N = 2 AUVs"),
        (["simulate", "--policy", f"madac:{n2}", "--agents", "4", "--sim", "sim2", "--out", str(tmp_path / "s")],
         "N = 2 AUVs"),
        (["compare", "--controllers", "pursuit,madac:pretrained", "--scenario", "G1", "--episodes", "1",
          "--out", str(tmp_path / "p")], "no pretrained madac policy for scenario 'G1'"),  # none ships for G1
        (["evaluate", "--policy", "maigdt:pretrained", "--scenario", "3", "--episodes", "1"],
         "no pretrained maigdt policy for scenario '3'"),
        (["compare", "--controllers", "gail-ppo:pretrained", "--episodes", "1", "--out", str(tmp_path / "g")],
         "no gail-ppo weights ship"),
    ]
    for argv, message in cases:
        assert main(argv + ["--quiet"] if argv[0] != "simulate" else argv) == 2, argv
        assert message in capsys.readouterr().err, argv
    assert not any(tmp_path.iterdir())


def test_pretrained_and_a_folder_of_that_name_are_never_confused(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "pretrained").mkdir()
    shutil.copy(pretrained_path("madac", "1", 3), tmp_path / "pretrained" / "policy.safetensors")
    with pytest.raises(ValueError, match="both the shipped weights and a path"):
        make_policy("madac:pretrained")
    assert make_policy("madac:./pretrained").n_agents == 3  # the folder, by path
    # A bare path is the user's folder (N = 3), not the shipped N = 2 weights.
    assert main(["evaluate", "--policy", "pretrained", "--agents", "2", "--episodes", "1"]) == 2
    assert "N = 3 AUVs" in capsys.readouterr().err


def test_a_bare_path_is_read_as_the_policy_it_holds():
    assert policy_algorithm(pretrained_path("madac", "1", 2)) == "madac"
    assert policy_algorithm(pretrained_path("maigdt", "1", 2)) == "maigdt"
