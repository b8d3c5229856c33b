"""Commands that need no SUMO simulation do not import libsumo (a fresh process per case)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SSM = """<?xml version="1.0" encoding="UTF-8"?>
<SSMLog>
    <conflict begin="1.00" end="1.30" ego="a" foe="b">
        <minTTC time="1.20" position="10.00,-1.60" type="2" value="0.90" speed="20.00"/>
    </conflict>
</SSMLog>
"""


def _imports_libsumo(argv: list[str], cwd: Path) -> tuple[int, bool, str]:
    """Run ``main(argv)`` in a new process: its exit code, whether libsumo got imported, stderr."""
    code = (
        "import sys\n"
        "from ttc_sumo_cli.main import main\n"
        "try:\n"
        f"    rc = main({argv!r})\n"
        "except SystemExit as exc:\n"
        "    rc = exc.code\n"
        "print(rc, 'libsumo' in sys.modules)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    rc, imported = proc.stdout.split()[-2:]
    return int(rc), imported == "True", proc.stderr


@pytest.mark.parametrize(
    ("name", "argv", "code"),
    [
        ("version", ["--version"], 0),
        ("help", ["--help"], 0),
        ("run help", ["run", "--help"], 0),
        ("netgen", ["netgen", "--scenario", "simple", "--out", "net"], 0),
        ("report", ["report", "sumo_out", "--out", "report"], 0),
        ("report error", ["report", "nowhere", "--out", "report"], 2),
        ("export error", ["export", "--model", "no_such_model.zip", "--out", "ctl.zip"], 2),
        ("train error", ["train", "--batch-size", "99999", "--out", "run"], 2),
    ],
)
def test_commands_without_a_simulation_leave_libsumo_out(name, argv, code, tmp_path):
    (tmp_path / "sumo_out").mkdir()
    (tmp_path / "sumo_out" / "ssm.xml").write_text(SSM)
    rc, imported, err = _imports_libsumo(argv, tmp_path)
    assert rc == code, err
    assert not imported, f"{name}: libsumo was imported"
    if name == "netgen":
        assert (tmp_path / "net" / "ramp_merge.net.xml").exists()
    if name == "report":
        assert (tmp_path / "report" / "summary.csv").exists()


@pytest.mark.sumo
def test_a_run_does_import_libsumo(tmp_path):
    rc, imported, err = _imports_libsumo(["run", "--policy", "idle", "--episodes", "1"], tmp_path)
    assert rc == 0 and imported, err
