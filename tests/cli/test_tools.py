"""``ttc-sumo netgen``, ``report`` and ``export``: what they write, what they refuse before any work."""

from __future__ import annotations

from ttc_sumo_cli.main import main


def test_cli_netgen(tmp_path):
    assert main(["netgen", "--scenario", "hard", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "ramp_merge.net.xml").exists() and (tmp_path / "ramp_merge.sumocfg").exists()
    assert (tmp_path / "ramp_merge.nod.xml").exists() and (tmp_path / "ramp_merge.edg.xml").exists()


def test_outputs_that_cannot_be_written_are_refused(tmp_path, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("")
    assert main(["netgen", "--out", str(a_file)]) == 2
    assert capsys.readouterr().err == f"ttc-sumo: error: --out {a_file}: {a_file} is a file, not a directory\n"
    assert main(["report", str(tmp_path), "--out", str(a_file / "below")]) == 2
    assert "is a file, not a directory" in capsys.readouterr().err
    assert main(["export", "--model", "m.zip", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == f"ttc-sumo: error: --out {tmp_path}: is a directory; give a file name\n"
    assert main(["export", "--model", "m.zip", "--out", str(a_file)]) == 2
    assert capsys.readouterr().err == f"ttc-sumo: error: --out {a_file} exists; pass --force to replace it\n"
