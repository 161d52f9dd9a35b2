"""DaggerChain: one chain's settings, its name tags, row label and command-line flags agree."""
import shutil

import pytest

from fisher.cli import build_parser, _stage2_options
from fisher.experiments.dagger_chain import LABEL_SEPARATION_M, DaggerChain
from fisher.experiments.stage2 import plan

CHAINS = [DaggerChain(), DaggerChain(steps=3000), DaggerChain(3000, 5.0), DaggerChain(label_separation_m=8.0),
          DaggerChain(3000, labeller="apf-feedback"),
          DaggerChain(3000, 1.0, 8.0, "apf-feedback", ("1", "2", "3", "4", "5")),
          DaggerChain(3000, 2.5, 8.0, scenarios=("1", "2", "3", "4", "5")),
          DaggerChain(scenarios=("1", "4")), DaggerChain(3000, labeller="apf-feedback", demos=("1", "2", "3", "5")),
          DaggerChain(scenarios=("1", "4"), demos=("4",))]


@pytest.mark.parametrize("chain", CHAINS, ids=lambda c: c.tag() or "default")
def test_the_command_line_flags_of_a_chain_give_that_chain_back(chain):
    args = build_parser().parse_args(["reproduce", "table2", "--out", "x", "--dagger", "2"] + chain.flags().split())
    assert plan("table2", agents=[2], seeds=[0], **_stage2_options(args)).chain == chain


def test_tags_and_labels_tell_the_chains_apart():
    assert len({c.tag() for c in CHAINS}) == len(CHAINS) == len({c.row_label(2) for c in CHAINS})
    assert DaggerChain().tag() == "" and DaggerChain().row_label(3) == "FISHER + DAgger (K = 3)"
    # The first iteration's files depend on the labels alone: chains that differ only in training share them.
    assert DaggerChain(3000, 5.0, 8.0).labels_tag() == DaggerChain(label_separation_m=8.0).tag()
    # The filter's own spacing given as an int is the default chain, named as one.
    assert DaggerChain(label_separation_m=int(LABEL_SEPARATION_M)).tag() == ""
    assert DaggerChain(3000, 5.0).settings() == {"steps": 3000, "correction_weight": 5.0}


def test_settings_are_checked_and_need_iterations():
    assert DaggerChain.from_options(1, scenarios=["4"]) == DaggerChain()  # the runs' own scenario is the default
    assert DaggerChain.from_options(1, scenarios=["5", "1"]).scenarios == ("1", "5")
    for kwargs, says in ((dict(steps=-1), r"dagger_steps must be an integer in \[0, 1e8\]"),
                         (dict(correction_weight=0.5), r"dagger_correction_weight must be a number in \[1, 1000\)"),
                         (dict(label_separation_m=float("nan")), "dagger_label_separation_m must be a number"),
                         (dict(labeller="mpc"), "dagger_labeller must be one of"),
                         (dict(scenarios=["1", "G1"]), "dagger_scenarios must be distinct scenarios"),
                         (dict(demos=["1", "1"]), "dagger_demos must be distinct scenarios"),
                         (dict(correction_weight=2.0, labeller="apf-feedback"),
                          "dagger_correction_weight: only with the labeller 'self'")):
        with pytest.raises(ValueError, match=says):
            DaggerChain.from_options(1, **kwargs)
    with pytest.raises(ValueError, match=r"dagger_scenarios must be distinct scenarios of \['1', '4'\]"):
        DaggerChain.from_options(1, quick=True, scenarios=["2"])
    with pytest.raises(ValueError, match="dagger_labeller: a setting of the DAgger iterations; give dagger >= 1"):
        DaggerChain.from_options(0, labeller="apf-feedback")
    for bad in (dict(scenarios=("4", "1")), dict(scenarios=["1"]), dict(labeller="apf")):
        with pytest.raises(ValueError, match="DaggerChain"):
            DaggerChain(**bad)


def test_every_dagger_flag_is_named_where_it_is_refused(tmp_path, capsys):
    """Each --dagger* option of the parser is refused by the experiments without FISHER rows, by
    --report of a stage-1 figure, and listed among table2's options when a stage-1 option is given."""
    from fisher.cli import main
    parser_flags = sorted(o for a in build_parser()._subparsers._group_actions[0].choices["reproduce"]._actions
                          for o in a.option_strings if o.startswith("--dagger"))
    assert len(parser_flags) == 7
    values = {"--dagger": "1", "--dagger-steps": "10", "--dagger-correction-weight": "2",
              "--dagger-label-separation": "8", "--dagger-labeller": "apf-feedback", "--dagger-scenarios": "1,4",
              "--dagger-demos": "1"}
    for flag in parser_flags:
        out = tmp_path / "f"
        assert main(["reproduce", "fig6", "--quick", "--out", str(out), flag, values[flag]]) == 2
        assert f"{flag}: an option of table2 and table3" in capsys.readouterr().err and not out.exists()
        out.mkdir()
        (out / "experiment.json").write_text("{}")  # an experiment folder's stamp, so --report reads on
        assert main(["reproduce", "fig6", "--out", str(out), "--report", flag, values[flag]]) == 2
        assert f"{flag}: not an option of fig6" in capsys.readouterr().err
        shutil.rmtree(out)
    assert main(["reproduce", "table2", "--out", str(tmp_path / "t"), "--episodes", "5"]) == 2
    takes = capsys.readouterr().err
    assert all(flag in takes for flag in parser_flags)
    assert main(["reproduce", "fig8", "--out", str(tmp_path / "t"), "--episodes", "5"]) == 2
    assert "--dagger" not in capsys.readouterr().err


def test_the_labels_source_names_driver_spacing_and_labeller():
    """The relabelled datasets on disk are found again by this string: it must not drift."""
    digest = "0123456789abcdef" * 4
    assert DaggerChain().labels_source("run", digest) == "maigdt:run@0123456789ab labelled by cbf:maigdt:run"
    assert DaggerChain(3000, 1.0, 8.0, "apf-feedback").labels_source("run", digest) == \
        "maigdt:run@0123456789ab labelled by cbf (separation 8 m):apf-feedback"



def test_demonstrations_of_other_maps_get_a_file_each_and_name_their_scenario():
    """--dagger-demos: each layout's episodes shared out over the demonstrations, one file and one
    block of seeds each, the demonstration's scenario in the file's name and its recorded source."""
    from fisher.experiments.stage2 import dagger_identity
    p = plan("table2", agents=[4], seeds=[0], dagger=2, dagger_steps=3000, dagger_labeller="apf-feedback",
             dagger_demos=("5", "1", "2", "3"))
    base, k1, k2 = p.offline
    assert k2.chain.demos == ("1", "2", "3", "5") and k1.name.endswith("_dagger1ft3000apffbdm1+2+3+5")
    assert k2.dagger_units == (("4", "1"), ("4", "2"), ("4", "3"), ("4", "5"))
    assert k2.iteration_datasets(1) == [f"dagger1apffbdm1+2+3+5_{base.name}_d{d}.npz" for d in "1235"]
    blocks = [dagger_identity(k2, False, "0" * 64, "4", d) for d in "1235"]
    assert [s for b in blocks for s in b["seeds"]] == list(range(320_000, 320_020))  # blocks of 5
    assert {b["scenario"] for b in blocks} == {"4"}
    assert [b["expert"] for b in blocks] == [f"maigdt:{k1.name}@000000000000 reading scenario {d}'s APF "
                                             "demonstration labelled by cbf:apf-feedback" for d in "1235"]
    assert dagger_identity(k2, False, "0" * 64) == blocks[0]  # None: the first unit
    with pytest.raises(ValueError, match="must be one of"):
        dagger_identity(k2, False, "0" * 64, "4", "4")
    # With layouts of several scenarios: every (layout, demonstration) pair, layouts first.
    both = plan("table2", agents=[4], seeds=[0], dagger=1, dagger_scenarios=("1", "4"), dagger_demos=("2",))
    assert both.offline[1].iteration_datasets(1) == [f"dagger1on1+4dm2_{base.name}_s{s}_d2.npz" for s in "14"]
