"""A reference pose without ceremony (issue 32, item 1): report, workspace and serve take
their reference from --position/--rotation/--lengths or from [nominal]; without either
they exit 2 naming both ways; a report whose sections are not all computed exits 3 and
says which and why on stderr."""

import json
from pathlib import Path

import numpy as np
import pytest

import pcm
from pcm.analysis.reference import NO_REFERENCE, reference_pose, with_reference
from pcm.app.cli import main
from pcm.model.design import DesignError
from pcm.model.limits import ParameterError

PROTOTYPE = Path(pcm.__file__).parent / "model" / "designs" / "prototype.toml"
QUICK = ["--grid", "2", "--load-steps", "4", "--jobs", "1"]


@pytest.fixture
def bare(tmp_path) -> Path:
    """The prototype's design file without its [nominal] section."""
    text = PROTOTYPE.read_text()
    i = text.index("[nominal]")
    path = tmp_path / "bare.toml"
    path.write_text(text[:i] + text[text.index("[[leg]]", i):])
    assert pcm.load_design(path).nominal_position is None
    return path


def _names_both_ways(err: str) -> None:
    assert "--position" in err and "--lengths" in err and "[nominal]" in err, err


def test_with_reference_replaces_or_keeps_nominal_and_names_both_ways(bare):
    d = pcm.load_design(bare)
    with pytest.raises(DesignError, match="no reference configuration") as e:
        with_reference(d)
    assert NO_REFERENCE in str(e.value)
    r = with_reference(d, position=[0, 0, 0.4])
    assert r.nominal_position.tolist() == [0, 0, 0.4] and r.nominal_lengths is None
    assert r.nominal_rotation.tolist() == [0, 0, 0] and d.nominal_position is None
    with pytest.raises(ParameterError, match="rotation needs a position"):
        with_reference(d, rotation=[0, 0, 0.1])
    proto = pcm.load_design()                 # a given reference replaces [nominal] whole
    r = with_reference(proto, lengths=np.full(6, 0.41))
    assert r.nominal_position is None and r.nominal_lengths.tolist() == [0.41] * 6
    assert with_reference(proto) is proto
    # lengths alone: the reference pose is their forward kinematics'
    pose = reference_pose(r)
    fk = proto.forward(np.full(6, 0.41)).check()
    assert pose[:3] == pytest.approx(fk.position, abs=1e-12)
    with pytest.raises(DesignError, match="lengths_mm: expected 6"):
        with_reference(d, lengths=[0.4, 0.4])


def test_report_with_position_writes_every_section(bare, tmp_path, capsys):
    code = main(["report", "--design", str(bare), "--position", "0", "0", "400",
                 "--out", str(tmp_path / "r"), *QUICK])
    out, err = capsys.readouterr()
    assert code == 0, err
    md = (tmp_path / "r" / "report.md").read_text()
    assert "Not computed" not in md and "not computed" not in md
    assert "design_workspace_" in md and "## 5. Critical loads" in md
    assert out.startswith("report: ") and "not computed" not in err


def test_report_without_a_reference_exits_2_naming_both_ways(bare, tmp_path, capsys):
    assert main(["report", "--design", str(bare), "--out", str(tmp_path / "r"), *QUICK]) == 2
    _names_both_ways(capsys.readouterr().err)
    assert not (tmp_path / "r" / "report.md").exists()
    # the paper's report is of the prototype at its own pose
    assert main(["report", "--out", str(tmp_path / "p"), "--position", "0", "0", "400"]) == 2
    assert "--position: the paper's report" in capsys.readouterr().err


def test_a_report_with_a_section_not_computed_exits_3_saying_which(tmp_path, capsys,
                                                                   monkeypatch):
    from pcm.app import design_report
    from pcm.app.report_writer import NotComputed

    def broken(r):
        raise NotComputed("no way to compute it")
    monkeypatch.setattr(design_report, "DESIGN_SECTIONS",
                        (design_report.DESIGN_SECTIONS[0], ("Broken", broken)))
    monkeypatch.setattr(design_report, "maps_ahead", lambda r, grid: None)
    code = main(["report", "--design", str(PROTOTYPE), "--out", str(tmp_path), *QUICK])
    out, err = capsys.readouterr()
    assert code == 3 and out.startswith("report: ")
    assert "pcm: section 2 (Broken) not computed: no way to compute it" in err, err


def test_workspace_takes_the_reference_from_the_command_line(bare, capsys):
    argv = ["workspace", "--design", str(bare), "--vary", "x", "y", "--range", "-10", "10",
            "-10", "10", "--grid", "2", "--json"]
    assert main(argv[:-1]) == 2
    _names_both_ways(capsys.readouterr().err)
    assert main(argv + ["--position", "0", "0", "400"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert np.array(d["position_mm"])[..., 2] == pytest.approx(400.0)
    assert main(argv + ["--position", "0", "0", "400", "--rotation", "0", "0", "5"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert np.array(d["rotation_deg"])[..., 2] == pytest.approx(5.0, abs=1e-9)
    # lengths alone: the slice is about their forward kinematics pose
    assert main(argv + ["--lengths"] + ["406"] * 6) == 0
    d = json.loads(capsys.readouterr().out)
    z = pcm.load_design().forward(np.full(6, 0.406)).check().position[2] * 1e3
    assert np.array(d["position_mm"])[..., 2] == pytest.approx(z, abs=1e-6)
    assert main(argv + ["--rotation", "0", "0", "5"]) == 2
    assert "--rotation needs a position" in capsys.readouterr().err


def test_serve_takes_the_reference_and_refuses_none(bare, capsys, monkeypatch):
    from pcm.app import serve
    assert main(["serve", "--design", str(bare), "--port", "0"]) == 2
    _names_both_ways(capsys.readouterr().err)
    seen = []

    def app(design, **kw):          # the start state's design; then a clean stop
        seen.append(design)
        raise KeyboardInterrupt
    monkeypatch.setattr(serve, "create_app", app)
    assert main(["serve", "--design", str(bare), "--port", "0", "--position", "0", "0",
                 "400", "--rotation", "0", "0", "5"]) == 0
    assert seen[-1].nominal_position.tolist() == pytest.approx([0, 0, 0.4])
    assert seen[-1].nominal_rotation[2] == pytest.approx(np.radians(5))
    assert main(["serve", "--design", str(bare), "--port", "0", "--lengths"]
                + ["406"] * 6) == 0
    assert seen[-1].nominal_lengths.tolist() == pytest.approx([0.406] * 6)
    # the live session starts from that reference
    from pcm.app.live import LiveSession
    s = LiveSession(seen[-1])
    assert s.good.lengths.tolist() == pytest.approx([0.406] * 6)
    with pytest.raises(DesignError, match="no reference configuration"):
        LiveSession(pcm.load_design(bare))


def test_lengths_alone_keep_the_pose_a_platform_guide_holds():
    arch = pcm.load_design(Path(__file__).resolve().parents[1] / "examples" / "buckling"
                           / "snap_arch.toml")
    assert arch.platform_held
    r = with_reference(arch, lengths=arch.nominal_lengths * 1.001)
    assert r.nominal_position.tolist() == arch.nominal_position.tolist()
    assert r.nominal_lengths == pytest.approx(arch.nominal_lengths * 1.001)


@pytest.mark.parametrize("command", ["buckle", "load"])
def test_load_studies_hold_the_reference_lengths(bare, capsys, command):
    """pcm buckle and pcm load hold --lengths, else the lengths inverse kinematics gives
    at --position (the prototype at z = 400 mm: 405.282388 mm each), else [nominal]'s
    lengths_mm (the built-in prototype's: 406 mm each); without any, exit 2 naming both
    ways. The critical load (-z) is the same whichever way the same lengths come."""
    study = [command, "--direction", "0", "0", "-1", "--max", "80", "--load-steps", "8",
             "--json"]
    assert main(study + ["--design", str(bare)]) == 2
    _names_both_ways(capsys.readouterr().err)

    def critical(given):   # pcm load: steps past the critical load may not converge (1)
        assert main(study + given) in ((0,) if command == "buckle" else (0, 1, 3))
        return json.loads(capsys.readouterr().out)["critical_load_N"]

    at_400 = critical(["--lengths"] + ["405.282388"] * 6)
    assert at_400 is not None
    assert critical(["--design", str(bare), "--position", "0", "0", "400"]) == \
        pytest.approx(at_400, rel=1e-4)
    assert critical([]) == pytest.approx(critical(["--lengths"] + ["406"] * 6), rel=1e-9)
